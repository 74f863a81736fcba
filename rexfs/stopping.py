"""Where a run is stopped early: per-run deadlines and interrupt requests.

A time limit is a ``deadline``, a ``time.monotonic()`` value; :func:`time_limit` sets the deadline of
the code inside it (an inner scope can only shorten it). An interrupt (SIGINT / SIGTERM, through the
CLI's handler) is :func:`request_stop`. Every long loop calls :func:`check_stop` (the searches through
their :class:`rexfs.search.progress.Progress`, the jobs built on sequential SDP between SDP calls),
which raises :class:`TimedOut` past the deadline and :class:`Interrupted` after a stop request; the
caller catches :class:`Stopped` and returns its anytime answer with the exception's ``status``
(``timeout`` / ``interrupted``, :mod:`rexfs.status`).

This module is the ground floor: it imports nothing from rexfs but the status words.
"""

from __future__ import annotations

import time
from contextlib import contextmanager

from .status import INTERRUPTED, TIMEOUT


class Stopped(RuntimeError):
    """A run stopped before it finished; ``status`` is its outcome (timeout or interrupted)."""

    status = ""


class TimedOut(Stopped):
    """The run passed its deadline (``--timeout``)."""

    status = TIMEOUT


class Interrupted(Stopped):
    """SIGINT or SIGTERM asked the run to stop."""

    status = INTERRUPTED


_stop_request: str | None = None  # the signal's name once one arrived (set by the CLI's handler)
_scoped_deadline: float | None = None  # the deadline of the enclosing time_limit()
_stop_hooks: list = []  # called with the reason by request_stop (a batch tells its worker processes)


def request_stop(reason: str = "interrupted") -> None:
    """Ask every running search / job of this process to stop at its next check (signal-safe: a hook
    that fails is ignored)."""
    global _stop_request
    _stop_request = reason
    for hook in list(_stop_hooks):
        try:
            hook(reason)
        except Exception:  # a hook never turns a stop request into an error
            pass


@contextmanager
def on_stop(hook):
    """Within the block, :func:`request_stop` also calls ``hook(reason)`` (at once when a stop was already
    requested): how a batch passes a signal on to the runs in its worker processes."""
    _stop_hooks.append(hook)
    try:
        if _stop_request is not None:
            hook(_stop_request)
        yield
    finally:
        _stop_hooks.remove(hook)


def clear_stop() -> None:
    """Forget a stop request (a worker process starting a new run, the CLI after its command)."""
    global _stop_request
    _stop_request = None


def stop_requested() -> str | None:
    """The reason of the pending stop request (the signal's name), None when there is none."""
    return _stop_request


def scoped_deadline() -> float | None:
    """The deadline of the enclosing :func:`time_limit` scope (``time.monotonic()``; None: none)."""
    return _scoped_deadline


@contextmanager
def time_limit(deadline: float | None):
    """Within the block, :func:`check_stop` (and every search progress hook without its own deadline)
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
    """Raise :class:`Interrupted` after a stop request, :class:`TimedOut` past the deadline (``deadline``,
    else the enclosing :func:`time_limit` scope's)."""
    if _stop_request is not None:
        raise Interrupted(f"{label} interrupted ({_stop_request})")
    d = _scoped_deadline if deadline is None else deadline
    if d is not None and time.monotonic() > d:
        raise TimedOut(f"{label} passed its time limit")
