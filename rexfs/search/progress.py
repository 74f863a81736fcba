"""Progress lines on stderr for long searches, and where a run is stopped early.

Every search calls its :class:`Progress` in its main loop (at least once a second of work); that is
where a per-run time limit (``deadline``, a ``time.monotonic()`` value) and an interrupt request
(SIGINT / SIGTERM, see :func:`request_stop`) are honoured, by raising :class:`SearchTimeout` or
:class:`SearchInterrupted`. The searches catch them and return their anytime answer (incumbent and
proved lower bound); jobs built on sequential SDP call :func:`check_stop` between SDP calls, with the
deadline of the enclosing :func:`time_limit` scope.

The first progress line comes at once, then at most one per ``interval``.
"""

from __future__ import annotations

import time
from contextlib import contextmanager

from ..reporters import ProgressLine
from ..status import INTERRUPTED, TIMEOUT


class SearchStopped(RuntimeError):
    """A run stopped before it finished; ``status`` is its outcome (timeout or interrupted)."""

    status = ""


class SearchTimeout(SearchStopped):
    """The run passed its deadline (``--timeout``)."""

    status = TIMEOUT


class SearchInterrupted(SearchStopped):
    """SIGINT or SIGTERM asked the run to stop."""

    status = INTERRUPTED


_stop_request: str | None = None  # the signal's name once one arrived (set by the CLI's handler)
_scoped_deadline: float | None = None  # the deadline of the enclosing time_limit()


def request_stop(reason: str = "interrupted") -> None:
    """Ask every running search / job of this process to stop at its next check (signal-safe)."""
    global _stop_request
    _stop_request = reason


def clear_stop() -> None:
    global _stop_request
    _stop_request = None


def stop_requested() -> str | None:
    return _stop_request


@contextmanager
def time_limit(deadline: float | None):
    """Within the block, :func:`check_stop` (and every :class:`Progress` without its own deadline)
    enforces ``deadline`` (``time.monotonic()``; None: none)."""
    global _scoped_deadline
    old = _scoped_deadline
    if deadline is not None:  # an inner scope can only shorten the time left
        _scoped_deadline = deadline if old is None else min(old, deadline)
    try:
        yield
    finally:
        _scoped_deadline = old


def check_stop(label: str = "run", deadline: float | None = None) -> None:
    """Raise :class:`SearchInterrupted` after a stop request, :class:`SearchTimeout` past the deadline."""
    if _stop_request is not None:
        raise SearchInterrupted(f"{label} interrupted ({_stop_request})")
    d = _scoped_deadline if deadline is None else deadline
    if d is not None and time.monotonic() > d:
        raise SearchTimeout(f"{label} passed its time limit")


class Progress:
    """A search's progress hook: ``progress(message_fn)`` checks the deadline and stop requests and, if
    ``enabled``, writes ``[label  elapsed s] message_fn()`` (at once, then at most once per ``interval``
    seconds) through :class:`rexfs.reporters.ProgressLine`."""

    def __init__(self, label: str, enabled: bool = True, interval: float = 1.0, stream=None,
                 deadline: float | None = None):
        self.label, self.enabled, self.interval = label, enabled, interval
        self.line = ProgressLine(stream, in_place=False)
        self.deadline = deadline if deadline is not None else _scoped_deadline
        self.value_scale = 1.0  # internal units -> the problem's (rexfs.problem.scaling), for messages
        self._start = time.perf_counter()
        self._last = self._start - interval  # the first call prints at once

    def __getstate__(self):  # a stream does not pickle; worker processes report nothing
        state = self.__dict__.copy()
        state["line"] = ProgressLine(in_place=False)
        state["enabled"] = False
        return state

    def check(self) -> None:
        """Only the deadline and stop checks (for inner loops whose messages would be noise)."""
        check_stop(f"{self.label} search", self.deadline)

    def __call__(self, message_fn) -> None:
        check_stop(f"{self.label} search", self.deadline)
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last >= self.interval:
            self._last = now
            self.line.write(f"[{self.label} {now - self._start:7.1f}s] {message_fn()}")
