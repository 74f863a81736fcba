"""The status vocabulary: every status a rexfs result carries, here and nowhere else.

A reader of ``result.json`` or ``index.csv`` never meets a word this module does not define.

Answers (a finished run; exit code 0 unless said otherwise):

* ``optimal``: solved to full tolerance -- a search's global optimum over the candidates (to
  ``tol``), a solver's optimum.
* ``feasible``: a point satisfying every constraint was found and checked (force closure, a BMI).
* ``infeasible``: proved infeasible (a solver certificate, a relaxation proof); no answer exists.
* ``reachable``: a posture reaching the target (reach), or a verified reachable grasp (grasp).
* ``unreachable``: proved unreachable (reach); grasp: none of the top combinations was verified
  reachable (each rejection says why).
* ``partial``: a job over many targets whose answers differ (reach: ``counts`` says how many of each).
  A reach job's status is the outcome shared by all its targets, else ``partial`` (:func:`aggregate`).
* ``unknown``: the method stopped without an answer (iteration limit of a heuristic, no proof either way).
* ``numerical_failure``: a solver failed (iteration limit, stalled progress, reduced accuracy) after
  the adapter's retries where it mattered -- never counted as infeasible. Exit code 3 (uncertified).

Stopped runs (the best answer so far is still written):

* ``timeout``: the run passed its deadline (``--timeout``). Exit code 4.
* ``interrupted``: SIGINT or SIGTERM. Exit code 130.
* ``error``: the run raised (the runner's ``error.json``, a damaged ``result.json`` in a report).

Solver outcomes (an adapter's, :mod:`rexfs.solvers.status`; never a job's -- a caller that cannot
use them reports ``numerical_failure``):

* ``inexact``: converged to the backend's reduced tolerances only (clarabel's ``AlmostSolved``).
* ``inexact_infeasible``: an infeasibility ray to reduced accuracy only (``AlmostPrimalInfeasible``).

Parts of a result:

* ``improved`` / ``unchanged``: polishing (``refined.status``) moved the contacts to a better rho, or not.
* ``held`` / ``slipped``: the physics check (``physics.json``, :mod:`rexfs.physics`): the object held
  at every W_R vertex in MuJoCo, or slipped at one at least.
* ``above_bound``: Subproblem 1 stopped at a vertex above the incumbent's bound (the combination
  cannot beat it); internal to the searches, never written.
"""

from __future__ import annotations

from collections.abc import Iterable

from . import exit_codes

OPTIMAL = "optimal"
FEASIBLE = "feasible"
INFEASIBLE = "infeasible"
REACHABLE = "reachable"
UNREACHABLE = "unreachable"
PARTIAL = "partial"
UNKNOWN = "unknown"
NUMERICAL_FAILURE = "numerical_failure"
TIMEOUT = "timeout"
INTERRUPTED = "interrupted"
ERROR = "error"
IMPROVED = "improved"
UNCHANGED = "unchanged"
ABOVE_BOUND = "above_bound"
HELD = "held"
SLIPPED = "slipped"
INEXACT = "inexact"
INEXACT_INFEASIBLE = "inexact_infeasible"

VOCABULARY = frozenset({OPTIMAL, FEASIBLE, INFEASIBLE, REACHABLE, UNREACHABLE, PARTIAL, UNKNOWN, NUMERICAL_FAILURE,
                        TIMEOUT, INTERRUPTED, ERROR, IMPROVED, UNCHANGED, HELD, SLIPPED, ABOVE_BOUND, INEXACT, INEXACT_INFEASIBLE})

# a sweep counts these runs as failed (and reruns them with retry_failed)
FAILED = (ERROR, TIMEOUT, NUMERICAL_FAILURE, UNKNOWN)

# the exit code of a single run by its status; every other status of a finished run is exit_codes.OK
EXIT_CODES = {NUMERICAL_FAILURE: exit_codes.UNCERTIFIED, TIMEOUT: exit_codes.TIMEOUT,
              INTERRUPTED: exit_codes.INTERRUPTED}


def exit_code(status: str) -> int:
    """The exit code of a single run that ended with ``status``."""
    return EXIT_CODES.get(status, exit_codes.OK)


def aggregate(outcomes: Iterable[str]) -> str:
    """The status of a job over many targets: the outcome they all share, else ``partial``;
    ``unknown`` when there is none."""
    seen = set(outcomes)
    if not seen:
        return UNKNOWN
    return seen.pop() if len(seen) == 1 else PARTIAL
