"""The progress reporters of every long run, written on stderr by one writer (:class:`ProgressLine`).

* a search's timed lines ``[fast     3.0s] ...``: :class:`rexfs.search.progress.Progress`;
* a job's counter ``name: k/n what`` (reach targets, grasp combinations): :func:`counter`;
* a sweep's bar ``[####....] done / failed / running / ETA``: :class:`ProgressBar`.

On a terminal the counter and the bar rewrite one line in place (``\\r``, a newline after the last
update); elsewhere (a log file, a pipe) every update is a line of its own. Nothing here imports rexfs.
"""

from __future__ import annotations

import sys
import time

__all__ = ["ProgressLine", "counter", "ProgressBar"]


class ProgressLine:
    """Writes progress text to ``stream`` (None: ``sys.stderr`` when writing, so a reporter pickles and
    follows a redirected stderr). ``in_place``: rewrite one terminal line; None: only when the stream is
    a terminal; False: one line per update."""

    def __init__(self, stream=None, in_place: bool | None = None):
        self.stream, self.in_place = stream, in_place

    def write(self, text: str, last: bool = True) -> None:
        """Show ``text``; ``last``: the final update of an in-place line (it ends the line)."""
        stream = self.stream or sys.stderr
        in_place = self.in_place
        if in_place is None:
            in_place = hasattr(stream, "isatty") and stream.isatty()
        if in_place:
            print("\r" + text, end="\n" if last else "", file=stream, flush=True)
        else:
            print(text, file=stream, flush=True)


def counter(name: str, what: str, stream=None):
    """A ``progress(k, n)`` hook printing ``name: k/n what`` about 50 times a run (and at ``k = n``)."""
    line = ProgressLine(stream)

    def progress(k, n):
        if k == n or k % max(1, n // 50) == 0:
            line.write(f"{name}: {k}/{n} {what}", last=k == n)

    return progress


class ProgressBar:
    """done / failed / running / ETA of ``total`` runs on ``jobs`` workers; ``failed``: the statuses
    counted as failed. ``done`` and ``failed`` may be preset (runs finished before a resume)."""

    def __init__(self, total: int, jobs: int, quiet: bool = False, stream=None, failed=()):
        self.total, self.jobs, self.quiet = total, jobs, quiet
        self.failed_statuses = tuple(failed)
        self.line = ProgressLine(stream)
        self.done = self.failed = 0
        self.t0 = time.perf_counter()

    def update(self, row: dict | None = None) -> None:
        """Count the finished run ``row`` (None: none, only redraw) and show the bar."""
        if row is not None:
            self.done += 1
            self.failed += row.get("status") in self.failed_statuses
        if self.quiet:
            return
        left = self.total - self.done
        el = time.perf_counter() - self.t0
        eta = el / self.done * left if self.done else float("nan")
        running = min(self.jobs, left)
        width = 24
        fill = int(width * self.done / max(self.total, 1))
        bar = "#" * fill + "." * (width - fill)
        eta_s = "?" if eta != eta else time.strftime("%H:%M:%S", time.gmtime(eta))
        self.line.write(f"[{bar}] {self.done}/{self.total} done, {self.failed} failed, {running} running, ETA {eta_s}",
                        last=not left)
