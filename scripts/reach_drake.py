"""Cross-check of the reachability map with Drake's InverseKinematics (SNOPT), the strongest
nonlinear peer (benchmark-only extra: `pip install ".[bench]"`).

On the targets of `results/reach_map_runs` (run scripts/reach_map.py first), Drake's IK puts the
palm frame of the same URDF on each target (position box +-1e-5 m, joint limits on) from 5 uniform
random starts. Reports how many of our `reachable` / `unknown` / `unreachable` / `numerical_failure`
targets it reaches; it must reach none that we proved unreachable (exit 1 and nothing written if it
does). Writes reach_drake.md into ``--out`` (default: a new temporary folder; ``results`` only with
5 starts on the committed map's runs, see scripts/_outputs.py).

Usage: python scripts/reach_drake.py --out results     # the committed results/reach_drake.md
       python scripts/reach_drake.py --starts 1 --runs /tmp/map/reach_map_runs
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from rexfs.exit_codes import BAD_INPUT
from rexfs.io import write_text_atomic
from rexfs.robots.models import BUILTIN_URDF
from _outputs import RESULTS, fail, output_dir

SCRIPT = "reach_drake.py"
RUNS = RESULTS / "reach_map_runs"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=5)
    ap.add_argument("--runs", default=str(RUNS), help="the reach map's run folders (default: the committed map's)")
    ap.add_argument("--out", help="output folder (default: a new temporary folder)")
    args = ap.parse_args(argv)
    try:
        from pydrake.all import InverseKinematics, MultibodyPlant, Parser, Solve
    except ImportError:
        fail(SCRIPT, 'pydrake is not installed: pip install ".[bench]"', BAD_INPUT)
    canonical = args.starts == 5 and Path(args.runs).resolve() == RUNS.resolve()
    out = output_dir(SCRIPT, args.out, RESULTS, canonical, f"--starts {args.starts} --runs {args.runs}")
    answers = []
    for f in sorted(Path(args.runs).glob("*/result.json")):
        answers += json.loads(f.read_text())["answers"]
    answers.sort(key=lambda a: a["index"])
    if not answers:
        fail(SCRIPT, f"no answers in {args.runs}: run scripts/reach_map.py first", BAD_INPUT)
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(BUILTIN_URDF))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link"))
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    palm = plant.GetFrameByName(answers[0]["palm_link"])
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    rng = np.random.default_rng(0)
    reached = np.zeros(len(answers), bool)
    t0 = time.perf_counter()
    solver = None
    for k, a in enumerate(answers):
        t = np.asarray(a["target"], float)
        ik = InverseKinematics(plant, ctx)
        ik.AddPositionConstraint(palm, np.zeros(3), plant.world_frame(), t - 1e-5, t + 1e-5)
        prog, q = ik.prog(), ik.q()
        for _ in range(args.starts):
            prog.SetInitialGuess(q, rng.uniform(lo, hi))
            res = Solve(prog)
            solver = res.get_solver_id().name()
            if res.is_success():
                plant.SetPositions(ctx, res.GetSolution(q))
                p = plant.CalcRelativeTransform(ctx, plant.world_frame(), palm).translation()
                if np.linalg.norm(p - t) <= 1e-4:
                    reached[k] = True
                    break
    wall = time.perf_counter() - t0
    outcome = np.array([a["outcome"] for a in answers])
    lines = ["# Reachability map: Drake InverseKinematics cross-check", "",
             f"{len(answers)} targets of `results/reach_map.md`; Drake {solver} from {args.starts} random starts each "
             f"(`python scripts/reach_drake.py --out results`), {wall / len(answers) * 1e3:.1f} ms a target.", "",
             "| our outcome | targets | reached by Drake |", "|---|---|---|"]
    for name in ("reachable", "unknown", "unreachable", "numerical_failure"):
        sel = outcome == name
        if sel.any():
            lines.append(f"| {name} | {int(sel.sum())} | {int(reached[sel].sum())} |")
    bad = int(reached[outcome == "unreachable"].sum())
    lines += ["", f"Targets we proved unreachable that Drake reached: {bad} (must be 0).", ""]
    print("\n".join(lines))
    if bad:
        fail(SCRIPT, f"Drake reached {bad} targets we proved unreachable; nothing written")
    write_text_atomic(out / "reach_drake.md", "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
