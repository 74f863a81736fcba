"""``job = "grasp"``: candidates -> certified search (top K) -> polish -> reachability with an arm and
a hand; the config format is :mod:`rexfs.config.grasp`, the files written those of :mod:`rexfs.robots.pipeline`."""

from __future__ import annotations

from pathlib import Path

from ..config.grasp import GraspConfig, GraspSpec, parse
from .base import Job, run_counted
from .reach import summary


def run(spec: GraspSpec, out_dir: Path, **kw):
    from ..robots.pipeline import run_parsed

    return run_counted(run_parsed, spec, spec.job, "combinations checked", out_dir, **kw)


def row(d: dict) -> dict:
    ch, s = d.get("chosen") or {}, d.get("search") or {}
    return {"rho": d.get("rho"), "rank": ch.get("rank"), "contacts": " ".join(map(str, ch.get("contacts") or [])),
            "rejected": len(d.get("rejected") or []), "search_status": s.get("status"), "search_rho": s.get("rho"),
            "search_s": s.get("time")}


# no report plot: each run folder has its own posture.png
JOB = Job("grasp", parse, run, summary, row,
          ("rho", "rank", "contacts", "rejected", "search_status", "search_rho", "search_s"),
          sections=frozenset(GraspConfig.model_fields) - {"name", "job"}, schema=GraspConfig)
