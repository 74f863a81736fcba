"""The one progress writer: a tqdm bar in place on a terminal; in a log, plain lines (no carriage return)
at once, then at most one per LOG_INTERVAL seconds, and the last; the three reporters' lines."""

import io
import pickle

from rexfs.reporters import LOG_INTERVAL, Display, ProgressBar, counter
from rexfs.search.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


class Clock:
    """A fake ``time.monotonic``: ``step`` seconds pass at every reading."""

    def __init__(self, step: float):
        self.now, self.step = 0.0, step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def test_a_bar_on_a_terminal_and_spaced_plain_lines_elsewhere():
    tty, log = Terminal(), io.StringIO()
    for stream in (tty, log):
        d = Display("reach", 100, "targets", stream, clock=Clock(1.0))
        for k in range(1, 101):
            d.show(k, last=k == 100)
    bar = tty.getvalue()
    assert "\r" in bar and bar.endswith("\n") and "100/100" in bar and "targets/s" in bar  # tqdm's rate
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue()
    # one reading of the clock per show and per due check: a line every LOG_INTERVAL / 2 updates
    assert lines[0] == "reach: 1/100 targets" and lines[-1] == "reach: 100/100 targets"
    assert len(lines) <= 100 / (LOG_INTERVAL / 2) + 2, lines


def test_log_lines_are_at_least_the_interval_apart():
    clock, log, stamps = Clock(0.25), io.StringIO(), []
    d = Display("x", 1000, "it", log, clock=clock)
    for k in range(1000):
        before = log.getvalue().count("\n")
        d.show(k)
        if log.getvalue().count("\n") > before:
            stamps.append(clock.now)
    assert len(stamps) > 3 and min(b - a for a, b in zip(stamps, stamps[1:])) >= LOG_INTERVAL


def test_counter_in_a_log_prints_the_first_and_the_last():
    log = io.StringIO()
    hook = counter("reach", "targets", stream=log)
    for k in range(1, 201):
        hook(k, 200)
    assert log.getvalue().splitlines() == ["reach: 1/200 targets", "reach: 200/200 targets"]


def test_progress_bar_counts_failed_statuses():
    tty = Terminal()
    bar = ProgressBar(2, 4, stream=tty, failed=("error",), clock=Clock(1.0))
    bar.update({"status": "optimal"})
    bar.update({"status": "error"})
    out = tty.getvalue()
    assert "1/2" in out and "0 failed, 1 running" in out
    assert out.endswith("\n") and "2/2" in out and "1 failed, 0 running" in out
    log = io.StringIO()
    bar = ProgressBar(2, 4, stream=log, failed=("error",), clock=Clock(0.0))  # frozen time: the last line shows
    bar.update({"status": "optimal"})
    bar.update({"status": "error"})
    assert log.getvalue().splitlines() == ["1/2 done, 0 failed, 1 running, ETA 00:00:00",
                                           "2/2 done, 1 failed, 0 running, ETA 00:00:00"]
    quiet = io.StringIO()
    ProgressBar(1, 1, quiet=True, stream=quiet).update({"status": "optimal"})
    assert quiet.getvalue() == ""


def test_search_progress_lines_bar_and_pickling():
    log = io.StringIO()
    p = Progress("fast", True, interval=0.0, stream=log, total=10)
    p(lambda: "incumbent 1", lambda: (4, 0.5))
    assert log.getvalue().startswith("[fast ") and log.getvalue().endswith("s] incumbent 1\n")
    tty = Terminal()
    p = Progress("fast", True, interval=0.0, stream=tty, total=10)
    p(lambda: "incumbent 1", lambda: (4, 0.5))
    p.close()
    assert "6/10" in tty.getvalue() and "4 left, gap 50.0%" in tty.getvalue() and "incumbent" not in tty.getvalue()
    q = pickle.loads(pickle.dumps(p))  # worker processes report nothing
    assert not q.enabled and q.label == "fast"
