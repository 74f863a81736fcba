"""``job = "reach"``: palm-centre reachability of a robot (sec. 3.2 / 4.2 of Dai-Majumdar-Tedrake);
the config format and the files written are those of :mod:`rexfs.robots.reach_job`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..reporters import counter
from .base import Job, default_name


@dataclass(frozen=True)
class ReachSpec:
    """A parsed reach config: what :func:`rexfs.robots.reach_job.parse_reach` returns (the robot,
    loaded once, the targets of this part, the IK options) and the document (echoed into ``result.json``)."""

    name: str
    source: str
    document: dict
    parsed: tuple


def parse(doc: dict, source: str, base_dir: Path, *, name: str | None = None) -> ReachSpec:
    from ..robots.reach_job import parse_reach

    return ReachSpec(str(doc.get("name", default_name(source, name))), source, doc,
                     parse_reach(doc, source, base_dir))


def run(spec: ReachSpec, out_dir: Path, *, progress: bool = True, deadline: float | None = None,
        extra: dict | None = None) -> dict:
    from ..robots.reach_job import run_parsed
    from ..search.progress import time_limit

    hook = counter(spec.name, "targets") if progress else None
    with time_limit(deadline):
        return run_parsed(spec.parsed, spec.document, spec.source, out_dir, spec.name, extra=extra, progress=hook,
                          deadline=deadline)


def summary(res: dict) -> str:
    return f"{res['name']}: {res['status']} ({res['message']}, {res['timings']['wall']:.2f} s)"


def row(d: dict) -> dict:
    answers = d.get("answers") or []
    counts = d.get("counts") or {}
    nl = [a["nonlinear"] for a in answers if isinstance(a.get("nonlinear"), dict)]
    return {"targets": d.get("n_targets", len(answers)),
            **{k: counts.get(k) for k in ("reachable", "unreachable", "unknown", "numerical_failure")},
            "sdp_calls": sum(int(a.get("sdp_calls") or 0) for a in answers),
            "mean_time_s": d.get("mean_time"),
            "nonlinear_reached": sum(bool(n.get("reached")) for n in nl) if nl else None,
            "contradictions": (d.get("tolerance") or {}).get("contradictions")}


def plots(out: Path, rows: list[dict]) -> list[Path]:
    """The merged reachability map of every target the runs answered (Fig. 13-14)."""
    answers = [a for r in rows for a in r["_doc"].get("answers") or []
               if isinstance(a, dict) and {"target", "outcome", "sdp_calls"} <= set(a)]
    if len(rows) < 2 or not answers:
        return []  # one run's map is its own reach.png
    from ..viz.robot import plot_reach_map

    return [plot_reach_map(out / "reach_map.png", [a["target"] for a in answers], [a["outcome"] for a in answers],
                           [a["sdp_calls"] for a in answers], title=f"{len(answers)} targets of {len(rows)} runs")]


JOB = Job("reach", parse, run, summary, row,
          ("targets", "reachable", "unreachable", "unknown", "numerical_failure", "sdp_calls", "mean_time_s",
           "nonlinear_reached", "contradictions"), plots=plots,
          sections=frozenset({"robot", "reach", "output"}))
