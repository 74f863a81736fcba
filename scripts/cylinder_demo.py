"""The paper's cylinder demonstration (Dai-Majumdar-Tedrake Fig. 21-22) on the built-in IRB140 + hand.

An initial grasp at the tip of the cylinder (three contacts 120 degrees apart, 1.5 cm below the top)
against the pipeline's grasp (`configs/robot/cylinder_grasp.toml`: certified top-10 search on the
side, then arm-and-hand reachability, best first). Both grasps: rho by the exact SOCPs, joint angles
from the BMIs, verified by forward kinematics. Writes cylinder_grasp.md, .png, .json and the
pipeline's run folder cylinder_grasp_run/ into ``--out`` (default: a new temporary folder;
``results`` for the committed demonstration, see scripts/_outputs.py). No reachable grasp fails the
demonstration: exit 1, no table written.

Usage: python scripts/cylinder_demo.py --out results     # the committed results/cylinder_grasp.md
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace

import numpy as np
import trimesh

from rexfs.problem.candidates import Candidates
from rexfs.io import write_json_atomic, write_text_atomic
from rexfs.config.grasp import parse_grasp
from rexfs.robots.pipeline import run_grasp
from rexfs.robots.reachability import Reachability
from rexfs.viz.robot import plot_posture
from rexfs.search.common import evaluate

from _outputs import RESULTS, ROOT, fail, output_dir

SCRIPT = "cylinder_demo.py"
CONFIG = ROOT / "configs" / "robot" / "cylinder_grasp.toml"


def main(argv=None) -> int:
    import argparse
    import tomllib

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="output folder (default: a new temporary folder)")
    args = ap.parse_args(argv)
    out = output_dir(SCRIPT, args.out, RESULTS, True)
    doc = tomllib.loads(CONFIG.read_text())
    t0 = time.perf_counter()
    source = str(CONFIG.relative_to(ROOT))  # as a user names it from the repository's root: no machine path
    res = run_grasp(doc, source, out / "cylinder_grasp_run", "cylinder_grasp").to_dict()
    t_pipe = time.perf_counter() - t0
    job = parse_grasp(doc, str(CONFIG))
    problem, chain, palm, faces = job.problem, job.chain, job.palm, job.faces
    pos, R_o, K = job.position, job.rotation, job.top
    geo = problem.geometry
    # the initial grasp at the tip: 120 degrees apart, 1.5 cm below the top, facing the robot
    z = geo.height / 2 - 0.015
    ang = np.radians([180.0, 300.0, 60.0])
    n_loc = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(3)])
    p_loc = np.column_stack([geo.radius * n_loc[:, :2], np.full(3, z)])
    tip = replace(problem, candidates=Candidates(p_loc, n_loc, problem.candidates.mu[:3]))
    rho_tip = float(evaluate(tip, range(3), total=False).rho)
    t1 = time.perf_counter()
    tip_ans, tip_tries = Reachability(chain, palm, faces, job.halfspaces, job.attempts,
                                      **job.ik_options).check(p_loc @ R_o.T + pos, n_loc @ R_o.T)
    t_tip = time.perf_counter() - t1
    ch = res["chosen"]
    if not ch:
        fail(SCRIPT, f"no reachable grasp among the top {K}: {res['message']}; no table written "
                     f"(the pipeline's run: {out / 'cylinder_grasp_run'})")
    mesh = geo.to_trimesh()
    mesh = trimesh.Trimesh(mesh.vertices @ R_o.T + pos, mesh.faces, process=False)
    postures = []
    if tip_ans:
        postures.append((tip_ans["joint_angles"], f"initial (tip): rho = {rho_tip:.3f} N", "tab:purple"))
    if ch:
        postures.append((ch["joint_angles"], f"optimized: rho = {ch['rho']:.3f} N", "0.15"))
    contacts = np.vstack([p_loc @ R_o.T + pos] + ([np.array(ch["contact_points"])] if ch else []))
    plot_posture(out / "cylinder_grasp.png", chain, postures, faces=faces, mesh=mesh, contacts=contacts,
                 title="IRB140 + 3-finger hand grasping a cylinder: tip grasp vs. optimized grasp",
                 zoom=(pos + [0, 0, 0.04], 0.13))
    rows = [("initial grasp at the tip", rho_tip, p_loc[:, 2] + pos[2], tip_ans, t_tip)]
    if ch:
        rows.append((f"pipeline (rank {ch['rank']} of the certified top {K})", ch["rho"],
                     np.array(ch["contact_points"])[:, 2], ch, t_pipe))
    lines = ["# The cylinder grasp (Fig. 21-22 analog)", "",
             f"Cylinder r = {geo.radius} m, h = {geo.height} m standing at {pos.tolist()} (base frame); 3 point "
             f"contacts, mu = {problem.candidates.mu[0]}; W_R: gravity of 0.3 kg plus 1 N horizontal pushes at the "
             f"centre. {problem.candidates.n} side candidates. Command: `python scripts/cylinder_demo.py`.", "",
             "| grasp | rho (N) | contact heights (m) | reachable | time (s) |", "|---|---|---|---|---|"]
    for name, rho, zs, ans, t in rows:
        lines.append(f"| {name} | {rho:.4f} | {', '.join(f'{v:.3f}' for v in zs)} | "
                     f"{'yes' if ans else 'no'} | {t:.1f} |")
    lines += ["", f"rho improves by {100 * (1 - ch['rho'] / rho_tip):.1f} % from the tip grasp to the optimized one "
              "(the paper reports its Q1 rising over the alternation, Fig. 23; here the certified optimum over "
              "the sampled side)." if ch else "", "",
              "Joint angles (rad) of the optimized grasp, by URDF joint name:", ""]
    if ch:
        lines += [", ".join(f"`{k}` {v:.4f}" for k, v in ch["joint_angles"].items()), "",
                  f"Rejected before it: {len(res['rejected'])} combinations.", ""]
    lines += ["![posture](cylinder_grasp.png)", ""]
    write_text_atomic(out / "cylinder_grasp.md", "\n".join(lines))
    write_json_atomic(out / "cylinder_grasp.json", {"tip": {"rho": rho_tip, "points": (p_loc @ R_o.T + pos).tolist(),
                                                            "answer": tip_ans, "tries": tip_tries},
                                                    "optimized": ch, "pipeline_time": t_pipe})
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
