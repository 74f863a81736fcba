"""Progress lines on stderr for long searches, at most one a second."""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, label: str, enabled: bool = True, interval: float = 1.0, stream=None):
        self.label, self.enabled, self.interval = label, enabled, interval
        self.stream = stream or sys.stderr
        self._last = time.perf_counter()
        self._start = self._last
        self._printed = False

    def __call__(self, message_fn) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last >= self.interval:
            self._last = now
            self._printed = True
            print(f"[{self.label} {now - self._start:7.1f}s] {message_fn()}", file=self.stream, flush=True)

    def done(self, message: str) -> None:
        if self.enabled and self._printed:
            print(f"[{self.label} {time.perf_counter() - self._start:7.1f}s] {message}", file=self.stream, flush=True)
