"""What every job kind provides (:class:`Job`).

A job kind is one module of :mod:`rexfs.jobs` defining ``JOB = Job(...)``, registered by one line in
:data:`rexfs.jobs.JOBS`. The CLI (``rexfs run``), the runner (:mod:`rexfs.experiments.runner`) and
``rexfs report`` only look kinds up there.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..result import Result


@dataclass(frozen=True)
class Job:
    """One job kind.

    * ``parse(doc, source, base_dir, *, name=None) -> Spec``: validate a config document (read from
      ``source``; relative paths against ``base_dir``) into a frozen spec with at least ``name``
      (``name``: the default when the document has none; else the stem of ``source``), raising
      :class:`~rexfs.errors.InputError` naming the field. Nothing is written.
    * ``run(spec, out_dir, *, progress, deadline, extra) -> Result``: run it, writing ``result.json``
      (its ``to_dict()``, see :mod:`rexfs.result`) and the kind's other files into ``out_dir`` (the
      caller stages it); returns the result. ``progress``: progress lines on stderr; ``deadline``:
      ``time.monotonic()`` past which the run writes its anytime result (status timeout); ``extra``:
      the runner's keys (``run_id``, ``fields``) that ``result.json`` opens with.
    * ``summary(doc) -> str``: the line ``rexfs run`` prints, from the ``result.json`` document.
    * ``row(doc) -> dict`` and ``columns``: the kind's row and its columns in ``rexfs report``;
      ``plots(out, rows) -> [paths]``: the report's figures of this kind's rows (None: none).
    * ``options(spec, *, method, top, dask=None) -> Spec``: the spec with the ``rexfs run`` options
      ``--method`` / ``--top`` applied, and the Dask client of ``--dask`` splitting one run (None: the kind
      takes none, they are ignored; ``--dask`` runs it as a batch of one on the cluster).
    * ``sections``: the top-level tables of its configs (besides ``name`` and ``job``): how
      ``rexfs sweep`` tells a config handed to it by mistake.
    * ``schema``: the pydantic model of its config files (:mod:`rexfs.config`), printed as JSON Schema
      by ``rexfs schema``.
    """

    name: str
    parse: Callable[..., Any]
    run: Callable[..., Result]
    summary: Callable[[dict], str]
    row: Callable[[dict], dict]
    columns: tuple[str, ...]
    plots: Callable[[Path, list], list] | None = None
    options: Callable[..., Any] | None = None
    sections: frozenset[str] = frozenset()
    schema: type | None = None


def run_counted(run_parsed: Callable[..., Result], spec, parsed, what: str, out_dir: Path, *, progress: bool = True,
                deadline: float | None = None, extra: dict | None = None) -> Result:
    """The run of a kind whose work is counted in ``what`` (targets, combinations):
    ``run_parsed(parsed, document, source, out_dir, name, *, extra, progress, deadline)`` within the
    deadline, with a :func:`rexfs.reporters.counter` as its progress hook."""
    from ..reporters import counter
    from ..stopping import time_limit

    hook = counter(spec.name, what) if progress else None
    with time_limit(deadline):
        return run_parsed(parsed, spec.document, spec.source, out_dir, spec.name, extra=extra, progress=hook,
                          deadline=deadline)
