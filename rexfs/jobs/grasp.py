"""``job = "grasp"``: candidates -> certified search (top K) -> polish -> reachability with an arm and
a hand; the config format and the files written are those of :mod:`rexfs.robots.pipeline`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..config.search import SECTIONS
from ..reporters import counter
from .base import Job, default_name
from .reach import summary


@dataclass(frozen=True)
class GraspSpec:
    """A parsed grasp config: the :class:`rexfs.robots.pipeline.GraspJob` (search problem sampled and
    robot loaded once) and the document (echoed into ``result.json``)."""

    name: str
    source: str
    document: dict
    job: object


def parse(doc: dict, source: str, base_dir: Path, *, name: str | None = None) -> GraspSpec:
    from ..robots.pipeline import parse_grasp

    return GraspSpec(str(doc.get("name", default_name(source, name))), source, doc,
                     parse_grasp(doc, source, base_dir, name=name))


def run(spec: GraspSpec, out_dir: Path, *, progress: bool = True, deadline: float | None = None,
        extra: dict | None = None) -> dict:
    from ..robots.pipeline import run_parsed
    from ..search.progress import time_limit

    hook = counter(spec.name, "combinations checked") if progress else None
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
          sections=frozenset(SECTIONS - {"name", "job"}) | {"robot", "pipeline"})
