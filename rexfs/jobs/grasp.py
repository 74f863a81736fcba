"""``job = "grasp"``: candidates -> certified search (top K) -> polish -> reachability with an arm and
a hand; the config format is :mod:`rexfs.config.grasp`, the files written those of :mod:`rexfs.robots.pipeline`."""

from __future__ import annotations

from pathlib import Path

from ..config.grasp import GraspConfig, GraspSpec, parse
from .base import Job, stderr_counter
from .reach import summary


def run(spec: GraspSpec, out_dir: Path, *, progress: bool = True, deadline: float | None = None,
        extra: dict | None = None) -> dict:
    from ..robots.pipeline import run_parsed
    from ..search.progress import time_limit

    hook = stderr_counter(spec.name, "combinations checked") if progress else None
    with time_limit(deadline):
        return run_parsed(spec.job, spec.document, spec.source, out_dir, spec.name, extra=extra, progress=hook,
                          deadline=deadline)


def row(d: dict) -> dict:
    ch, s = d.get("chosen") or {}, d.get("search") or {}
    return {"rho": d.get("rho"), "rank": ch.get("rank"), "contacts": " ".join(map(str, ch.get("contacts") or [])),
            "rejected": len(d.get("rejected") or []), "search_status": s.get("status"), "search_rho": s.get("rho"),
            "search_s": s.get("time")}


# no report plot: each run folder has its own posture.png
JOB = Job("grasp", parse, run, summary, row,
          ("rho", "rank", "contacts", "rejected", "search_status", "search_rho", "search_s"),
          sections=frozenset(GraspConfig.model_fields) - {"name", "job"}, schema=GraspConfig)
