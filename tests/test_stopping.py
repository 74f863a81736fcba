"""rexfs.stopping: deadlines (an inner time_limit only shortens the time left), stop requests (check_stop
raises the stop with its status word; on_stop hooks hear of a request, also one made before), and the
search's names for the same classes."""

import time

import pytest

import rexfs.search.progress as progress
from rexfs import stopping
from rexfs.status import INTERRUPTED, TIMEOUT


@pytest.fixture(autouse=True)
def _no_stop_left():
    stopping.clear_stop()
    yield
    stopping.clear_stop()


def test_an_inner_time_limit_only_shortens_the_time_left():
    now = time.monotonic()
    assert stopping.scoped_deadline() is None
    with stopping.time_limit(now + 100):
        with stopping.time_limit(now + 1000):
            assert stopping.scoped_deadline() == now + 100
        with stopping.time_limit(now + 10):
            assert stopping.scoped_deadline() == now + 10
        with stopping.time_limit(None):
            assert stopping.scoped_deadline() == now + 100
        assert stopping.scoped_deadline() == now + 100
    assert stopping.scoped_deadline() is None


def test_check_stop_raises_timeout_past_the_deadline_and_interrupted_after_a_request():
    stopping.check_stop("x")  # no deadline, no request
    with pytest.raises(stopping.TimedOut, match="x passed its time limit") as e:
        stopping.check_stop("x", deadline=time.monotonic() - 1)
    assert e.value.status == TIMEOUT
    with stopping.time_limit(time.monotonic() - 1), pytest.raises(stopping.TimedOut):
        stopping.check_stop()
    stopping.request_stop("SIGTERM")
    assert stopping.stop_requested() == "SIGTERM"
    with pytest.raises(stopping.Interrupted, match=r"x interrupted \(SIGTERM\)") as e:
        stopping.check_stop("x", deadline=time.monotonic() + 100)
    assert e.value.status == INTERRUPTED and isinstance(e.value, stopping.Stopped)


def test_on_stop_hooks_hear_a_request_once_each_and_a_failing_hook_is_ignored():
    heard = []

    def broken(reason):
        raise RuntimeError("a hook that fails")

    with stopping.on_stop(heard.append), stopping.on_stop(broken):
        stopping.request_stop("SIGINT")
    stopping.request_stop("again")  # the hooks are gone
    assert heard == ["SIGINT"]
    with stopping.on_stop(heard.append):  # a request made before: heard at once
        assert heard == ["SIGINT", "again"]


def test_the_search_names_are_the_same_classes_and_functions():
    assert progress.SearchStopped is stopping.Stopped
    assert progress.SearchTimeout is stopping.TimedOut and progress.SearchInterrupted is stopping.Interrupted
    assert progress.check_stop is stopping.check_stop and progress.time_limit is stopping.time_limit
    assert progress.request_stop is stopping.request_stop and progress.stop_requested is stopping.stop_requested
