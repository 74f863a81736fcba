"""Collision avoidance before and after, side by side in one run: each robot config runs three times,
with ``[collision] enabled = false`` (the pipeline as it was: fingertips on their contacts, nothing else
constrained), with collision avoidance on and the hand's postures from its BMI, repaired
(``hand_search = "bmi"``), and on as by default (``hand_search = "floating"``: the floating hand
started outside the object), and every chosen posture is measured by the same independent check (:func:`rexfs.collision.check.check_collisions`: pinocchio + coal
distances and trimesh signed distances against the object's real mesh and the table). Writes
``collision.md`` into ``--out`` (default: a new temporary folder; ``results`` only for the full run).

    python scripts/collision_table.py --out results   # the committed results/collision.md
    python scripts/collision_table.py --quick         # the Panda box only

Rows: the bundled UR5 + Allegro mustard and drill configs and the Panda gripper box, then the UR5 +
Allegro on the mustard bottle, the drill and the banana, each resting on a table in its most
probable stable pose (``configs/robot/tabletop/``). A run past ``--timeout`` is reported as such.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import tomli_w

from rexfs.cli import main as rexfs
from rexfs.collision.check import check_collisions
from rexfs.config.common import read_toml
from rexfs.config.grasp import parse_grasp
from rexfs.experiments.runner import resolve_paths
from rexfs.io import write_text_atomic
from rexfs.robots.clearance import build_scene, place_object, rules_of
from _outputs import RESULTS, ROOT, fail, output_dir

SCRIPT = "collision_table.py"
CONFIGS = ("robot/ur5_allegro_mustard", "robot/ur5_allegro_drill", "robot/panda_gripper_box",
           "robot/tabletop/ur5_allegro_mustard_table", "robot/tabletop/ur5_allegro_drill_table",
           "robot/tabletop/ur5_allegro_banana_table")
MODES = {"off": {"enabled": False}, "on, hand BMI + repair": {"enabled": True, "hand_search": "bmi"},
         "on, floating hand": {"enabled": True, "hand_search": "floating"}}
TIMEOUT = {"off": 600, "on, hand BMI + repair": 240, "on, floating hand": 600}  # s per run


def run(name: str, mode: str, work: Path) -> tuple[dict, dict, str]:
    """``(result.json, the config document, its path)`` of one run of ``configs/<name>.toml``."""
    src = ROOT / "configs" / f"{name}.toml"
    doc = resolve_paths(read_toml(src), src.parent)
    doc["output"] = {"plot": False}
    doc.setdefault("collision", {}).update(MODES[mode])
    tag = f"{Path(name).name}-{list(MODES).index(mode)}"
    cfg = work / f"{tag}.toml"
    cfg.write_text(tomli_w.dumps(doc))
    code = rexfs(["run", str(cfg), "--out", str(work / tag), "--quiet", "--timeout", str(TIMEOUT[mode])])
    if code not in (0, 4) or not (work / tag / "result.json").is_file():  # 4: timeout
        fail(SCRIPT, f"{tag}: rexfs run exited {code}")
    result = json.loads((work / tag / "result.json").read_text())
    return result, doc, str(cfg)


def measure(result: dict, doc: dict, source: str) -> dict | None:
    """The independent check of the chosen posture, with collision avoidance's scene and rules."""
    if result.get("chosen") is None:
        return None
    on = {**doc, "collision": {**doc.get("collision", {}), "enabled": True}}
    job = parse_grasp(on, source)
    R, p, _ = place_object(job)
    scene, _ = build_scene(job, R, p)
    return check_collisions(job.urdf, result["chosen"]["joint_angles"], scene, rules_of(job), job.chain)


def row(name: str, mode: str, result: dict, check: dict | None) -> str:
    chosen = result.get("chosen")
    wall, search = result["timings"]["wall"], result["search"].get("time", float("nan"))
    tried = len(result["rejected"]) + (chosen is not None)
    accepted = f"{int(chosen is not None)} of {tried}" if tried else "-"
    if chosen is None or check is None:
        return (f"| `{Path(name).name}` | {mode} | {result['status']} | {search:.1f} | {wall:.1f} "
                f"| - | - | - | - | {accepted} |")
    tip = chosen.get("position_error")
    table = check.get("table_clearance")
    return (f"| `{Path(name).name}` | {mode} | {result['status']} (rank {chosen['rank']}) | "
            f"{search:.1f} | {wall:.1f} | {1e3 * check['deepest_penetration']:.1f} (`{check['deepest_link']}`) | "
            f"{1e3 * check['deepest_fingertip_penetration']:.1f} | {tip:.1e} | "
            f"{'-' if table is None else f'{1e3 * table:.1f}'} | {accepted} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the Panda box only")
    ap.add_argument("--out", help="output folder (default: a new temporary folder)")
    args = ap.parse_args(argv)
    out = output_dir(SCRIPT, args.out, RESULTS, not args.quick, "--quick")
    names = [n for n in CONFIGS if "panda" in n] if args.quick else list(CONFIGS)
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for name in names:
            for mode in MODES:
                result, doc, source = run(name, mode, Path(work))
                rows.append(row(name, mode, result, measure(result, doc, source)))
                print(rows[-1], file=sys.stderr, flush=True)
    md = ["# Collision avoidance: the hand and the arm out of the object and the table", "",
          f"Generated by `python scripts/collision_table.py{' --quick' if args.quick else ''}` on 2 cores shared with "
          "other jobs (times are indicative). Each config runs with `[collision] enabled = false` (off: the pipeline "
          "constrains the fingertips only) and twice with collision avoidance on (every link clears the object's "
          "convex pieces by 1 mm, a fingertip (its tip link) may press 2 mm into them, separating planes prove it): the hand's "
          "postures from its BMI, repaired (`hand_search = \"bmi\"`), and from the floating hand started outside the "
          "object (`hand_search = \"floating\"`, the default). "
          "Every chosen posture is then measured by the same independent check against the object's real mesh "
          "(pinocchio + coal distances, trimesh signed distances of points on and inside every collision element) "
          "and the table. Deepest link: the deepest point inside the mesh of any link that is not a fingertip (the distal phalanges included); "
          "deepest fingertip: of the fingertips (the tip spheres); tip error: "
          "the fingertips' distance from their contacts (forward kinematics); table: the least distance of any link "
          "not mounted on the table; accepted: combinations of the search's top K with a verified (and, when on, "
          f"collision-free) posture, of those tried (the pipeline stops at the first). Runs stop after "
          f"{TIMEOUT['off']} s ({TIMEOUT['on, hand BMI + repair']} s with the hand BMI).", "",
          "| config | collision | status | search (s) | pipeline wall (s) | deepest link (mm) | deepest fingertip (mm) "
          "| tip error (m) | table (mm) | accepted |",
          "|---|---|---|---|---|---|---|---|---|---|", *rows, ""]
    write_text_atomic(out / "collision.md", "\n".join(md))
    print(f"{SCRIPT}: wrote {out / 'collision.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
