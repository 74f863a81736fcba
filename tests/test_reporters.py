"""The one progress writer: in place on a terminal, a line per update elsewhere; the three reporters' lines."""

import io
import pickle

from rexfs.reporters import ProgressBar, ProgressLine, counter
from rexfs.search.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_in_place_on_a_terminal_and_a_line_per_update_elsewhere():
    tty, log = Terminal(), io.StringIO()
    for stream in (tty, log):
        line = ProgressLine(stream)
        line.write("a", last=False)
        line.write("b")
    assert tty.getvalue() == "\ra\rb\n"
    assert log.getvalue() == "a\nb\n"


def test_counter_prints_about_fifty_times_and_the_last():
    log = io.StringIO()
    hook = counter("reach", "targets", stream=log)
    for k in range(1, 201):
        hook(k, 200)
    lines = log.getvalue().splitlines()
    assert len(lines) == 50 and lines[-1] == "reach: 200/200 targets"


def test_progress_bar_counts_failed_statuses():
    tty = Terminal()
    bar = ProgressBar(2, 4, stream=tty, failed=("error",))
    bar.update({"status": "optimal"})
    bar.update({"status": "error"})
    out = tty.getvalue()
    assert out.startswith("\r[" + "#" * 12 + "." * 12 + "] 1/2 done, 0 failed, 1 running, ETA ")
    assert out.endswith("2/2 done, 1 failed, 0 running, ETA 00:00:00\n")
    quiet = io.StringIO()
    ProgressBar(1, 1, quiet=True, stream=quiet).update({"status": "optimal"})
    assert quiet.getvalue() == ""


def test_search_progress_lines_and_pickling():
    log = io.StringIO()
    p = Progress("fast", True, interval=0.0, stream=log)
    p(lambda: "incumbent 1")
    assert log.getvalue().startswith("[fast ") and log.getvalue().endswith("s] incumbent 1\n")
    q = pickle.loads(pickle.dumps(p))  # worker processes report nothing
    assert not q.enabled and q.label == "fast"
