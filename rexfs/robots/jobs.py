"""CLI glue for the robot jobs (``reach``, ``grasp``): validate first, then run and summarize."""

from __future__ import annotations

from pathlib import Path

from .pipeline import parse_grasp, run_grasp
from .reach_job import parse_reach, run_reach

RUNNERS = {"reach": run_reach, "grasp": run_grasp}
PARSERS = {"reach": parse_reach, "grasp": parse_grasp}


def run_robot_job(job: str, doc: dict, path: Path, args) -> int:
    PARSERS[job](doc, str(path))  # validated before anything is written
    name = str(doc.get("name", path.stem))
    out = Path(args.out) if args.out else Path("results") / name
    progress = None
    if not args.quiet:
        import sys

        what = "targets" if job == "reach" else "combinations checked"

        def progress(k, n):
            if k == n or k % max(1, n // 50) == 0:
                print(f"\r{name}: {k}/{n} {what}", end="\n" if k == n else "", file=sys.stderr, flush=True)
    res = RUNNERS[job](doc, str(path), out, name, progress=progress)
    if not args.quiet:
        print(f"{name}: {res['status']} ({res['message']}, {res['timings']['wall']:.2f} s) -> {out / 'result.json'}")
    return 3 if res["status"] == "numerical_failure" else 0
