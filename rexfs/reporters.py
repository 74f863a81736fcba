"""The progress of every long run, written on stderr by one writer (:class:`Display`).

* a search (:class:`rexfs.search.progress.Progress`): the combinations left and the bound gap;
* a job's counter ``name: k/n what`` (reach targets, grasp combinations): :func:`counter`;
* a sweep's runs done / failed / running: :class:`ProgressBar`.

On a terminal a display is one tqdm bar rewritten in place, with its rate and ETA; elsewhere (a log
file, a pipe) it is plain lines, without a carriage return: one at once, then at most one per
:data:`LOG_INTERVAL` seconds, and the last. tqdm: it measures rate and ETA, tells a terminal from a
file and sizes the bar to it, and is the progress bar most Python users already know. Nothing here
imports rexfs.
"""

from __future__ import annotations

import sys
import time
from typing import Callable

__all__ = ["LOG_INTERVAL", "Display", "counter", "ProgressBar"]

LOG_INTERVAL = 10.0  # s between two progress lines in a log
BAR_INTERVAL = 0.5  # s between two redraws of a terminal bar


class Display:
    """One progress display of ``total`` steps (``unit``) named ``desc`` on ``stream`` (None:
    ``sys.stderr`` when first written, so a display follows a redirected stderr). ``terminal``: a bar
    in place; None: when the stream is a terminal. ``interval``: seconds between two updates shown
    (None: :data:`BAR_INTERVAL` on a terminal, :data:`LOG_INTERVAL` elsewhere); ``clock``: seconds
    (tests pass a fake one)."""

    def __init__(self, desc: str, total: float | None, unit: str = "it", stream=None, terminal: bool | None = None,
                 interval: float | None = None, clock: Callable[[], float] = time.monotonic):
        self.desc, self.total, self.unit = desc, total, unit
        self.stream, self.terminal, self.interval, self.clock = stream, terminal, interval, clock
        self.bar = None
        self._last = -float("inf")

    def _stream(self):
        return self.stream or sys.stderr

    def _is_terminal(self) -> bool:
        if self.terminal is None:
            stream = self._stream()
            self.terminal = hasattr(stream, "isatty") and stream.isatty()
        return self.terminal

    def due(self) -> bool:
        """Whether a :meth:`show` now would be drawn (callers skip building its text otherwise)."""
        interval = self.interval
        if interval is None:
            interval = BAR_INTERVAL if self._is_terminal() else LOG_INTERVAL
        return self.clock() - self._last >= interval

    def show(self, n: float | None, postfix: str = "", line: Callable[[], str] | None = None,
             last: bool = False) -> None:
        """``n`` steps done (None: unknown, only the postfix changes), ``postfix`` after the bar;
        ``line()``: the text of a log line (default ``desc: n/total unit, postfix``); ``last``: the
        final update (always shown; it ends the bar)."""
        if not (last or self.due()):
            return
        self._last = self.clock()
        if self._is_terminal():
            self._draw(n, postfix, last)
        else:
            text = line() if line is not None else (f"{self.desc}: {n:g}/{self.total:g} {self.unit}"
                                                    + (f", {postfix}" if postfix else ""))
            print(text, file=self._stream(), flush=True)

    def _draw(self, n, postfix: str, last: bool) -> None:
        from tqdm import tqdm

        if self.bar is None:  # drawn only here (mininterval inf); the rate is the average since the start
            self.bar = tqdm(total=self.total, desc=self.desc, unit=self.unit, initial=n or 0, file=self._stream(),
                            dynamic_ncols=True, unit_scale=(self.total or 0) >= 1e5, mininterval=float("inf"), smoothing=0,
                            disable=False)
        elif n is not None and n > self.bar.n:
            self.bar.update(n - self.bar.n)
        self.bar.set_postfix_str(postfix, refresh=False)
        self.bar.refresh()
        if last:
            self.close()

    def close(self) -> None:
        """End the bar (a newline after it); nothing in a log."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __getstate__(self):  # a bar does not pickle; a copy in a worker starts none
        return self.__dict__ | {"bar": None}


def counter(name: str, what: str, stream=None, terminal: bool | None = None):
    """A ``progress(k, n)`` hook showing ``name: k/n what`` (:class:`Display`)."""
    display = None

    def progress(k, n):
        nonlocal display
        if display is None:
            display = Display(name, n, what, stream, terminal)
        display.show(k, last=k == n)

    return progress


class ProgressBar:
    """done / failed / running / ETA of ``total`` runs on ``jobs`` workers; ``failed``: the statuses
    counted as failed. ``done`` and ``failed`` may be preset (runs finished before a resume)."""

    def __init__(self, total: int, jobs: int, quiet: bool = False, stream=None, failed=(),
                 terminal: bool | None = None, clock: Callable[[], float] = time.monotonic):
        self.total, self.jobs, self.quiet = total, jobs, quiet
        self.failed_statuses = tuple(failed)
        self.display = Display("runs", total, "run", stream, terminal, clock=clock)
        self.done = self.failed = 0
        self.clock = clock
        self.t0 = clock()
        self._resumed = None  # runs done before the first update (not part of the rate)

    def update(self, row: dict | None = None) -> None:
        """Count the finished run ``row`` (None: none, only redraw) and show the bar."""
        if self._resumed is None:
            self._resumed = self.done
        if row is not None:
            self.done += 1
            self.failed += row.get("status") in self.failed_statuses
        if self.quiet:
            return
        left = self.total - self.done
        running = min(self.jobs, left)
        self.display.show(self.done, f"{self.failed} failed, {running} running",
                          line=lambda: f"{self.done}/{self.total} done, {self.failed} failed, {running} running, "
                                       f"ETA {self._eta(left)}", last=not left)

    def _eta(self, left: int) -> str:
        new = self.done - self._resumed
        if not new:
            return "?"
        return time.strftime("%H:%M:%S", time.gmtime((self.clock() - self.t0) / new * left))
