"""Exit codes of the ``rexfs`` command line (the README's table).

* ``OK`` (0): the run ended with an answer (optimal, infeasible, feasible, reachable, unreachable, ...)
  or a certificate verified.
* ``FAILED`` (1): ``rexfs verify`` rejected a certificate, or some runs of a batch / sweep failed.
* ``BAD_INPUT`` (2): bad input -- one line on stderr naming the file and the field; nothing written.
* ``UNCERTIFIED`` (3): a solver failure left the result uncertified (``numerical_failure``); written.
* ``TIMEOUT`` (4): the run passed ``--timeout``; its anytime result (incumbent, bound, gap) is written.
* ``INTERRUPTED`` (130): SIGINT or SIGTERM; the anytime result is written.
* ``INTERNAL`` (70, BSD's EX_SOFTWARE): a bug in rexfs -- an unexpected exception, reported as one line
  ``rexfs: internal error: ...`` instead of a traceback (``REXFS_TRACEBACK=1`` shows it). Never an
  answer to bad input: that is ``BAD_INPUT``.
"""

OK = 0
FAILED = 1
BAD_INPUT = 2
UNCERTIFIED = 3
TIMEOUT = 4
INTERRUPTED = 130
INTERNAL = 70
