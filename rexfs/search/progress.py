"""Progress lines on stderr for long searches, and where a search is stopped early.

Every search calls its :class:`Progress` in its main loop (at least once a second of work); that is
where a per-run time limit (``deadline``, a ``time.monotonic()`` value) and an interrupt request
(SIGINT / SIGTERM, see :func:`rexfs.stopping.request_stop`) are honoured, by raising
:class:`SearchTimeout` or :class:`SearchInterrupted`. The searches catch them and return their anytime
answer (incumbent and proved lower bound). The deadline and interrupt machinery itself is
:mod:`rexfs.stopping`; its names are re-exported here, and ``SearchStopped`` / ``SearchTimeout`` /
``SearchInterrupted`` are its ``Stopped`` / ``TimedOut`` / ``Interrupted``.

Shown (:class:`rexfs.reporters.Display`): on a terminal a bar of the combinations done out of C(n, m),
with the combinations left and the bound gap; elsewhere a line at once, then at most one per
:data:`rexfs.reporters.LOG_INTERVAL` seconds.
"""

from __future__ import annotations

import time

from ..reporters import Display
from ..stopping import (  # re-exported: the searches and the CLI import them from here
    Interrupted,
    Stopped,
    TimedOut,
    check_stop,
    clear_stop,
    on_stop,
    request_stop,
    scoped_deadline,
    stop_requested,
    time_limit,
)

# The search's names for the stop exceptions of rexfs.stopping (the same classes).
SearchStopped = Stopped
SearchTimeout = TimedOut
SearchInterrupted = Interrupted

__all__ = ["Progress", "SearchStopped", "SearchTimeout", "SearchInterrupted", "Stopped", "TimedOut", "Interrupted",
           "check_stop", "clear_stop", "on_stop", "request_stop", "scoped_deadline", "stop_requested", "time_limit"]


class Progress:
    """A search's progress hook: ``progress(message_fn, state=None)`` checks the deadline and stop
    requests and, if ``enabled``, shows the search (:class:`rexfs.reporters.Display` of ``total``
    combinations): ``state()`` gives (combinations left, relative gap (rho - lower bound) / rho or
    None) for the bar; a log line reads ``[label  elapsed s] message_fn()``. Both are called only when
    the display is due (``interval``: see :class:`~rexfs.reporters.Display`). :meth:`close` ends the bar."""

    def __init__(self, label: str, enabled: bool = True, interval: float | None = None, stream=None,
                 deadline: float | None = None, total: float | None = None, terminal: bool | None = None,
                 clock=time.monotonic):
        self.label, self.enabled = label, enabled
        self.display = Display(label, total, "comb", stream, terminal, interval, clock)
        self.deadline = deadline if deadline is not None else scoped_deadline()
        self.value_scale = 1.0  # internal units -> the problem's (rexfs.problem.scaling), for messages
        self._start = clock()

    def __getstate__(self):  # worker processes report nothing
        return self.__dict__ | {"display": Display(self.label, None), "enabled": False}

    def check(self) -> None:
        """Only the deadline and stop checks (for inner loops whose messages would be noise)."""
        check_stop(f"{self.label} search", self.deadline)

    def __call__(self, message_fn, state=None) -> None:
        check_stop(f"{self.label} search", self.deadline)
        if not (self.enabled and self.display.due()):
            return
        d = self.display
        if state is None:
            n, postfix = None, message_fn()
        else:
            left, gap = state()
            n = None if d.total is None else max(0, round(d.total - left))
            postfix = f"{left:.3g} left" + ("" if gap is None else f", gap {gap:.1%}")
        d.show(n, postfix, line=lambda: f"[{self.label} {d.clock() - self._start:7.1f}s] {message_fn()}")

    def close(self) -> None:
        self.display.close()
