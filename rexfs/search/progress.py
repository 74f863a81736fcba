"""Progress lines on stderr for long searches, at most one a second, and the run's deadline.

Every search calls its :class:`Progress` in its main loop; that is also where a per-run time
limit (``deadline``, a ``time.monotonic()`` value) is enforced by raising :class:`SearchTimeout`.
"""

from __future__ import annotations

import sys
import time


class SearchTimeout(RuntimeError):
    """The run passed its deadline (``--timeout``)."""


class Progress:
    def __init__(self, label: str, enabled: bool = True, interval: float = 1.0, stream=None,
                 deadline: float | None = None):
        self.label, self.enabled, self.interval = label, enabled, interval
        self.stream = stream or sys.stderr
        self.deadline = deadline
        self.value_scale = 1.0  # internal units -> the problem's (rexfs.scaling), for messages
        self._last = time.perf_counter()
        self._start = self._last

    def __getstate__(self):  # a stream does not pickle; worker processes report nothing
        state = self.__dict__.copy()
        state["stream"] = None
        state["enabled"] = False
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.stream = sys.stderr

    def __call__(self, message_fn) -> None:
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise SearchTimeout(f"{self.label} search passed its time limit")
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last >= self.interval:
            self._last = now
            print(f"[{self.label} {now - self._start:7.1f}s] {message_fn()}", file=self.stream, flush=True)
