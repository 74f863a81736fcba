"""The job kinds: a registry from the ``job`` of a config to its :class:`~rexfs.jobs.base.Job`.

The CLI, the runner and ``rexfs report`` consult only :data:`JOBS`. A new job kind is one module
here defining ``JOB = Job(name, parse, run, summary, row, columns, ...)`` plus one line below.
"""

from __future__ import annotations

from ..errors import InputError
from . import closure
from . import grasp
from . import reach
from . import search
from .base import Job

DEFAULT = "search"  # the job of a config without a ``job`` key

JOBS: dict[str, Job] = {
    "search": search.JOB,
    "closure": closure.JOB,
    "reach": reach.JOB,
    "grasp": grasp.JOB,
}

__all__ = ["DEFAULT", "JOBS", "Job", "is_config", "job_of", "names"]


def names() -> tuple[str, ...]:
    """The job kinds this version runs."""
    return tuple(JOBS)


def job_of(doc: dict, source: str | None = None) -> Job:
    """The job kind of a config document (its ``job``, default ``search``); InputError when unknown."""
    job = doc.get("job", DEFAULT)
    if not isinstance(job, str) or job not in JOBS:
        raise InputError(f"unknown job {job!r} (this version runs: {', '.join(JOBS)})", source=source, field="job")
    return JOBS[job]


def is_config(doc: dict) -> bool:
    """Whether a TOML document has the sections of a run config (of any job kind)."""
    return bool(set(doc) & ({"job"} | {t for job in JOBS.values() for t in job.sections}))
