"""CLI glue for the robot jobs (``reach``, ``grasp``): validate first, then run and summarize."""

from __future__ import annotations

from pathlib import Path

from .pipeline import parse_grasp, run_grasp
from .reach_job import parse_reach, run_reach

RUNNERS = {"reach": run_reach, "grasp": run_grasp}
PARSERS = {"reach": parse_reach, "grasp": parse_grasp}


def run_robot_job(job: str, doc: dict, path: Path, args, deadline: float | None = None) -> int:
    """One robot job from the CLI: validated and its ``--out`` checked before anything runs, its
    files staged and moved into place at once; ``deadline`` (``time.monotonic()``) from ``--timeout``."""
    from ..cli import status_exit_code
    from ..io import check_folder_name, check_output_folder, staged_folder
    from ..search.progress import time_limit

    PARSERS[job](doc, str(path))  # validated before anything is written
    name = check_folder_name(doc.get("name", path.stem), source=str(path))
    out = check_output_folder(Path(args.out) if args.out else Path("results") / name, replace=True)
    progress = None
    if not args.quiet:
        import sys

        what = "targets" if job == "reach" else "combinations checked"

        def progress(k, n):
            if k == n or k % max(1, n // 50) == 0:
                print(f"\r{name}: {k}/{n} {what}", end="\n" if k == n else "", file=sys.stderr, flush=True)
    with time_limit(deadline), staged_folder(out) as tmp:
        res = RUNNERS[job](doc, str(path), tmp, name, progress=progress)
    if not args.quiet:
        print(f"{name}: {res['status']} ({res['message']}, {res['timings']['wall']:.2f} s) -> {out / 'result.json'}")
    return status_exit_code(res["status"])
