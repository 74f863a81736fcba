"""The whole Allegro hand in MuJoCo under the dexterous-grasp benchmark's protocols, from one run:
each of the five YCB meshes of data/ycb held free in front of the UR5 (``--protocol fc``: pushes
along +-x, +-y, +-z) and resting on a table in its three most probable stable poses (``--protocol
tabletop``: lifted 10 cm), every grasp found by the pipeline with collision avoidance on
(configs/robot/ur5_allegro_mustard.toml and tabletop/ur5_allegro_mustard_table.toml with the mesh
and the pose swapped, and W_R the protocol's: its six pushes, or gravity plus pushes), then simulated by ``rexfs simulate`` (rexfs.physics.benchmark). Writes
hand_physics.md into ``--out`` (default: a new temporary folder; ``results`` for the committed table).

    python scripts/hand_physics.py --out results   # the committed results/hand_physics.md
    python scripts/hand_physics.py --quick         # the banana only (free and pose 0)
    python scripts/hand_physics.py --tip-body --out results   # results/hand_physics_tip_body.md
    python scripts/hand_physics.py --tip-body --tip-depth 1 --out results   # ..._tip_body_depth1mm.md

A pipeline run that ends without a grasp is a row with its status; a failed command fails the script.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import tomli_w

from rexfs.cli import main as rexfs
from rexfs.config.common import read_toml
from rexfs.experiments.runner import resolve_paths
from rexfs.io import write_text_atomic
from _outputs import BAD_INPUT, RESULTS, ROOT, fail, output_dir

SCRIPT = "hand_physics.py"
MESHES = ("mustard_bottle", "power_drill", "banana", "gelatin_box", "master_chef_can")
POSES = (0, 1, 2)
FREE = ROOT / "configs" / "robot" / "ur5_allegro_mustard.toml"
TABLE = ROOT / "configs" / "robot" / "tabletop" / "ur5_allegro_mustard_table.toml"
TIMEOUT = 300  # s per pipeline run
MASS, ACCEL, G = 0.1, 10.0, 9.81  # the protocols' object (kg), push (m/s^2) and gravity (tabletop)
PUSHES = [[s * ACCEL * MASS * (k == axis) for k in range(3)] + [0.0] * 3 for axis in range(3) for s in (-1, 1)]
LIFT = [[0.2 * MASS * G * a, 0.2 * MASS * G * b, -MASS * G, 0.0, 0.0, 0.0]
        for a, b in ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))]  # gravity plus 20 % pushes


def pipeline(mesh: str, pose: int | None, work: Path, order: str = "rank", tip_body: bool = False,
             tip_depth: float | None = None) -> tuple[Path, dict, float]:
    src = FREE if pose is None else TABLE
    doc = resolve_paths(read_toml(src), src.parent)
    doc["object"]["file"] = str(ROOT / "data" / "ycb" / f"{mesh}.obj")
    doc["output"] = {"plot": False}
    doc["name"] = f"{mesh}-{'free' if pose is None else f'pose{pose}'}-{order}"
    doc["pipeline"]["order"] = order
    doc.setdefault("collision", {})["tip_body"] = tip_body
    if tip_depth is not None:
        doc["collision"]["tip_depth"] = tip_depth
    if pose is not None:
        doc["scene"]["stable_pose"] = pose
    # the task the protocol tests: its six pushes (free, world frame = the object frame there), or gravity
    # plus pushes on the protocol's 100 g object (tabletop, world frame)
    doc["task"] = {"type": "vertices", "vertices": PUSHES if pose is None else LIFT}
    cfg = work / f"{doc['name']}.toml"
    cfg.write_text(tomli_w.dumps(doc))
    out = work / doc["name"]
    t0 = time.perf_counter()
    code = rexfs(["run", str(cfg), "--out", str(out), "--quiet", "--timeout", str(TIMEOUT)])
    if code not in (0, 4) or not (out / "result.json").is_file():
        fail(SCRIPT, f"{doc['name']}: rexfs run exited {code}")
    return out, json.loads((out / "result.json").read_text()), time.perf_counter() - t0


def simulate(out: Path, result: dict, protocol: str) -> tuple[str, str, float]:
    """``(result, detail, seconds)`` of ``rexfs simulate --protocol`` on a run folder ("-" without a grasp)."""
    if result.get("chosen") is None:
        return "-", "-", 0.0
    t0 = time.perf_counter()
    if rexfs(["simulate", str(out), "--protocol", protocol, "--quiet"]) != 0:
        fail(SCRIPT, f"{out.name}: rexfs simulate exited non-zero")
    b = json.loads((out / "benchmark.json").read_text())
    detail = (f"{sum(d['held'] for d in b['directions'])}/6 held" if protocol == "fc" else
              "-" if b["lifted"] is None else f"rose {max(1e3 * b['lifted']['rose'], 0.0):.0f} mm")
    return ("**success**" if b["success"] else "failure"), detail, time.perf_counter() - t0


def _pipeline_cell(result: dict) -> str:
    chosen = result.get("chosen")
    if chosen is None:
        return result["status"]
    if chosen.get("fallback"):
        return f"reachable (fallback {chosen['rank'] - len(result['search']['top'])})"
    return f"reachable (rank {chosen['rank']})"


def row(mesh: str, pose: int | None, certified, baseline) -> str:
    protocol = "fc" if pose is None else "tabletop"
    where = "free" if pose is None else f"table, pose {pose}"
    (out, result, wall), (bout, bresult, _) = certified, baseline
    outcome, detail, sim = simulate(out, result, protocol)
    boutcome, bdetail, _ = simulate(bout, bresult, protocol)
    chosen, bchosen = result.get("chosen"), bresult.get("chosen")
    rho = "-" if chosen is None else f"{chosen['rho']:.3g}"
    brho = "-" if bchosen is None else f"{bchosen['rho']:.3g}"
    if chosen is None:
        pen = start = grip = "-"
    else:
        check = result["check"]["collision"]
        b = json.loads((out / "benchmark.json").read_text())
        pen = f"{1e3 * check['deepest_penetration']:.1f} / {1e3 * check['deepest_fingertip_penetration']:.1f}"
        start, grip = f"{1e3 * b['start_penetration']:.1f}", f"{chosen['postures']['grip']['min_normal']:.2f}"
    return (f"| {mesh} | {where} | {protocol} | {_pipeline_cell(result)} | {rho} | {outcome} | {detail} | {pen} | "
            f"{start} | {grip} | {wall:.0f} | {sim:.0f} | {_pipeline_cell(bresult)} | {brho} | {boutcome} | "
            f"{bdetail} |")


def _case(text: str) -> tuple[str, int | None]:
    mesh, _, pose = text.strip().partition(":")
    if mesh not in MESHES or (pose and (not pose.isdigit() or int(pose) not in POSES)):
        fail(SCRIPT, f"--only: {text!r} is not a mesh of {', '.join(MESHES)} with an optional :pose of "
                     f"{', '.join(map(str, POSES))}", BAD_INPUT)
    return mesh, int(pose) if pose else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the banana only, free and in pose 0")
    ap.add_argument("--out", help="output folder (default: a new temporary folder)")
    ap.add_argument("--tip-body", action="store_true", help="[collision] tip_body = true (the fingertip's whole "
                    "rigid body may press tip_depth in): writes hand_physics_tip_body.md")
    ap.add_argument("--tip-depth", type=float, help="[collision] tip_depth in mm (default: the configs' 2 mm); "
                    "writes hand_physics[_tip_body]_depth<mm>mm.md")
    ap.add_argument("--only", help="these rows only, comma-separated: mesh (free) or mesh:pose, e.g. "
                    "banana,gelatin_box:0 (a check; the table is not committed)")
    args = ap.parse_args(argv)
    depth = None if args.tip_depth is None else args.tip_depth / 1e3
    if depth is not None and not 0 <= depth < 0.05:
        fail(SCRIPT, f"--tip-depth {args.tip_depth}: a depth in mm, at least 0 and below 50", BAD_INPUT)
    name = (f"hand_physics{'_tip_body' if args.tip_body else ''}"
            f"{'' if depth is None else f'_depth{args.tip_depth:g}mm'}.md")
    allowance = "2 mm" if depth is None else f"{args.tip_depth:g} mm"
    cases = [("banana", None), ("banana", 0)] if args.quick else \
        [(m, None) for m in MESHES] + [(m, p) for m in MESHES for p in POSES]
    if args.only:
        cases = [_case(c) for c in args.only.split(",")]
    partial = args.quick or args.only
    out = output_dir(SCRIPT, args.out, RESULTS, not partial, "--only" if args.only else "--quick")
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for mesh, pose in cases:
            rows.append(row(mesh, pose, pipeline(mesh, pose, Path(work), tip_body=args.tip_body, tip_depth=depth),
                            pipeline(mesh, pose, Path(work), "random", args.tip_body, depth)))
            print(rows[-1], file=sys.stderr, flush=True)
    cells = [r.split(" | ") for r in rows]
    done = sum("reachable" in c[3] and "unreachable" not in c[3] for c in cells)
    ranked = sum("(rank" in c[3] for c in cells)
    wins = sum("**success**" in c[5] for c in cells)
    ranked_wins = sum("**success**" in c[5] and "(rank" in c[3] for c in cells)
    bdone = sum("reachable" in c[12] and "unreachable" not in c[12] for c in cells)
    bwins = sum("**success**" in c[14] for c in cells)
    md = ["# The whole Allegro hand under the benchmark's protocols", "",
          f"Generated by `python scripts/hand_physics.py{' --quick' if args.quick else ''}"
          f"{f' --only {args.only}' if args.only else ''}"
          f"{' --tip-body' if args.tip_body else ''}"
          f"{'' if depth is None else f' --tip-depth {args.tip_depth:g}'}` on 2 cores shared with "
          "other jobs (times are indicative). Each grasp: the pipeline with collision avoidance on (UR5 + Allegro, "
          "the bundled hand-over and tabletop configs with the mesh and the stable pose swapped, W_R the protocol's: "
          "its six 1 N pushes free, gravity of its 100 g plus 20 % pushes on the table), its pregrasp -> "
          "grasp -> squeeze postures (rexfs.robots.squeeze: joint stiffness 5 N m/rad, the squeeze from the internal "
          "grip force that holds W_R by the hand's stiffness model; the pipeline skips combinations whose internal "
          "forces cannot press every contact by 5 % of the largest, `[pipeline] min_grip`, and rejects postures "
          "whose springs hold W_R from no grip, `[pipeline] hold`), then `rexfs simulate --protocol fc` (held "
          "free: a push of 10 m/s^2 x 100 g along "
          "each of +-x, +-y, +-z for 2 s; success when the object moves < 5 cm, turns < 15 deg and has stopped "
          "creeping, in all six) or `--protocol tabletop` (on the table under gravity, 100 g: the palm lifted 10 cm "
          "in 1 s and held 1 s; success within 5 cm of a rigid hold and < 15 deg). The whole hand collides with the "
          "object's convex pieces; the palm is held (fixed for fc, on a lift for tabletop; the arm is not "
          "simulated). Friction 0.6 / 0.02. Penetration: the deepest link / fingertip inside the real mesh "
          "(check.collision, mm); start: MuJoCo's deepest hand contact at the grasp posture (mm); grip: the least "
          "normal force of the squeeze's internal force (N; 0: the contacts cannot squeeze the object on their "
          "own); rho: the largest contact force the grasp needs for any wrench of W_R (N). Baseline: the same "
          "pipeline on random feasible combinations of the same candidates that pass the hand's reach test "
          "(`[pipeline] order = \"random\"`, seed 0), tried in the order drawn: what the certified ranking buys. "
          "Fallback: the bundled configs' `[pipeline] fallback = 128` -- when none of the ranking's 128 best is "
          "reachable, random feasible combinations tried lowest rho first (not covered by the optimum's "
          "certificate; their rho says what they cost). "
          + (f"`[collision] tip_body = true`: a fingertip's whole rigid body, its distal phalanx included, may press "
             f"tip_depth ({allowance}) into the pieces (the default lets only the tip link's own elements; every other "
             "link keeps 1 mm); the link column then excludes the distal phalanges." if args.tip_body else
             f"Collision rules: every link 1 mm off the pieces, the tip spheres alone may press {allowance} in "
             "(`--tip-body`: hand_physics_tip_body.md, the distal phalanges allowed that too)."),
          "",
          f"**The pipeline: {wins} of {len(rows)}** grasps succeed ({done} found: {ranked} from the certified "
          f"ranking, of which {ranked_wins} succeed, and {done - ranked} by its fallback); **random baseline: "
          f"{bwins} of {len(rows)}** ({bdone} found).", "",
          "| object | where | protocol | pipeline | rho (N) | result | detail | penetration link / tip (mm) | start (mm) "
          "| grip (N) | pipeline (s) | simulate (s) | baseline pipeline | baseline rho (N) | baseline result | "
          "baseline detail |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|", *rows, ""]
    write_text_atomic(out / name, "\n".join(md))
    print(f"{SCRIPT}: wrote {out / name}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
