"""The start-up guard of the ``rexfs`` command: SIGINT or SIGTERM before :func:`rexfs.cli.main` can handle them
(while Python imports the command's modules, ~0.1 s, longer on a loaded machine) end the process
with the same one line and exit status 130 as later, never a traceback. Installed first by every way
in -- the console script and ``python -m rexfs`` (:mod:`rexfs.__main__`), ``python -m rexfs.cli`` --
and handed back to
Python's own handling when ``main`` starts (:func:`restore`). A signal ignored by the parent (a
background job's SIGINT) stays ignored."""

from __future__ import annotations

import os
import signal

SIGNALS = (signal.SIGINT, signal.SIGTERM)
INTERRUPTED = 130  # rexfs.exit_codes.INTERRUPTED, without importing it (this module must load first and fast)


def _early(signum, frame):  # nothing has been written yet: end at once
    os.write(2, b"rexfs: interrupted\n")
    os._exit(INTERRUPTED)


def guard() -> None:
    """Install the start-up handler for every signal the process does not ignore."""
    for s in SIGNALS:
        if signal.getsignal(s) not in (signal.SIG_IGN, None):
            signal.signal(s, _early)


def restore() -> None:
    """Python's defaults back where :func:`guard` installed its handler (KeyboardInterrupt for SIGINT)."""
    for s, default in zip(SIGNALS, (signal.default_int_handler, signal.SIG_DFL)):
        if signal.getsignal(s) is _early:
            signal.signal(s, default)
