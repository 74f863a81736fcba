"""What every job kind provides (:class:`Job`) and how a finished run's status becomes an exit code.

A job kind is one module of :mod:`rexfs.jobs` defining ``JOB = Job(...)``, registered by one line in
:data:`rexfs.jobs.JOBS`. The CLI (``rexfs run``), the runner (:mod:`rexfs.experiments.runner`) and
``rexfs report`` only look kinds up there.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .. import exit_codes
from ..solvers.status import INTERRUPTED, NUMERICAL_FAILURE, TIMEOUT

# The exit code of a single run, by the status of its result.json -- the shared vocabulary of
# rexfs.solvers.status; a job kind declares nothing else: every other status of a finished run is OK.
STATUS_EXIT = {NUMERICAL_FAILURE: exit_codes.UNCERTIFIED, TIMEOUT: exit_codes.TIMEOUT,
               INTERRUPTED: exit_codes.INTERRUPTED}


def status_exit_code(status: str) -> int:
    """The exit code of a single run that ended with ``status``."""
    return STATUS_EXIT.get(status, exit_codes.OK)


@dataclass(frozen=True)
class Job:
    """One job kind.

    * ``parse(doc, source, base_dir, *, name=None) -> Spec``: validate a config document (read from
      ``source``; relative paths against ``base_dir``) into a frozen spec with at least ``name``
      (``name``: the default when the document has none; else the stem of ``source``), raising
      :class:`~rexfs.errors.InputError` naming the field. Nothing is written.
    * ``run(spec, out_dir, *, progress, deadline, extra) -> dict``: run it, writing ``result.json``
      (and the kind's other files) into ``out_dir`` (the caller stages it); returns the result
      document. ``progress``: progress lines on stderr; ``deadline``: ``time.monotonic()`` past which
      the run writes its anytime result (status timeout); ``extra``: keys added to ``result.json``.
    * ``summary(result) -> str``: the line ``rexfs run`` prints.
    * ``row(result) -> dict`` and ``columns``: the kind's row and its columns in ``rexfs report``;
      ``plots(out, rows) -> [paths]``: the report's figures of this kind's rows (None: none).
    * ``options(spec, *, method, top) -> Spec``: the spec with the ``rexfs run`` options ``--method`` /
      ``--top`` applied (None: the kind takes none, they are ignored).
    * ``sections``: the top-level tables of its configs (besides ``name`` and ``job``): how
      ``rexfs sweep`` tells a config handed to it by mistake.
    """

    name: str
    parse: Callable[..., Any]
    run: Callable[..., dict]
    summary: Callable[[dict], str]
    row: Callable[[dict], dict]
    columns: tuple[str, ...]
    plots: Callable[[Path, list], list] | None = None
    options: Callable[..., Any] | None = None
    sections: frozenset[str] = frozenset()


def default_name(source: str, name: str | None) -> str:
    """The name a run gets when its document has none."""
    return Path(source).stem if name is None else name
