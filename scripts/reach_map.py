"""Reachability map of the built-in IRB140 + hand (Dai-Majumdar-Tedrake sec. 4.2, Fig. 13-14).

Runs `configs/robot/reach_map.sweep.toml` (10,000 palm-centre targets in a 0.6 m cube, 20 runs of
500) through the experiment runner (joblib processes; resumable), then merges the parts:
fractions reachable / proved unreachable / unknown, the SDP-call histogram of the reachable ones,
time per query, and the nonlinear cross-check (scipy least squares from 5 random starts on the same
targets): how many `unknown` it reaches and that it never reaches a target proved unreachable.
Writes results/reach_map.md, results/reach_map.png and results/reach_map_summary.json.

Usage: python scripts/reach_map.py [--jobs N] [--samples N] [--runs DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from rexfs.experiments import run_sweep
from rexfs.io import write_json_atomic, write_text_atomic
from rexfs.robots.plot import plot_reach_map

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "configs" / "robot" / "reach_map.sweep.toml"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=-1)
    ap.add_argument("--samples", type=int, default=None, help="override the 10,000 (e.g. a quick look)")
    ap.add_argument("--runs", default=str(ROOT / "results" / "reach_map_runs"), help="run folders (resumable)")
    ap.add_argument("--out", default=str(ROOT / "results"))
    args = ap.parse_args(argv)
    sweep = SWEEP
    if args.samples:
        tmp = Path(tempfile.mkdtemp())
        base = (SWEEP.parent / "reach_map.toml").read_text().replace("samples = 10000", f"samples = {args.samples}")
        (tmp / "reach_map.toml").write_text(base)
        (tmp / "reach_map.sweep.toml").write_text(SWEEP.read_text())
        sweep = tmp / "reach_map.sweep.toml"
    rows = run_sweep(sweep, args.runs, jobs=args.jobs)
    bad = [r for r in rows if r["status"] not in ("done",)]
    answers = []
    for r in rows:
        f = Path(args.runs) / r["folder"] / "result.json"
        if f.exists():
            answers += json.loads(f.read_text())["answers"]
    answers.sort(key=lambda a: a["index"])
    T = np.array([a["target"] for a in answers])
    out = np.array([a["outcome"] for a in answers])
    calls = np.array([a["sdp_calls"] for a in answers])
    times = np.array([a["time"] for a in answers])
    nl = np.array([a.get("nonlinear", {}).get("reached", False) for a in answers])
    nl_t = np.array([a.get("nonlinear", {}).get("time", np.nan) for a in answers])
    n = len(answers)
    # a least-squares "reach" is within 1e-4 m; for a proved-unreachable target that is a contradiction
    # only if its best residual is ~0: polish each such solution to its minimal residual
    from rexfs.robots.models import builtin_robot
    from rexfs.robots.nonlinear_ik import min_residual

    chain = builtin_robot()
    tol_cases = []
    for a in answers:
        nlr = a.get("nonlinear", {})
        if a["outcome"] == "unreachable" and nlr.get("reached"):
            tol_cases.append({"index": a["index"], "target": a["target"],
                              "min_residual": min_residual(chain, a["palm_link"], a["target"], nlr["joint_angles"])})
    import yourdfpy  # an independent URDF reader: every reachable answer's palm by its own FK

    from rexfs.robots.models import BUILTIN_URDF

    u = yourdfpy.URDF.load(str(BUILTIN_URDF), load_meshes=False)
    fk_err = []
    for a in answers:
        if a["outcome"] == "reachable":
            u.update_cfg(np.array([a["joint_angles"][k] for k in u.actuated_joint_names]))
            fk_err.append(float(np.linalg.norm(u.get_transform(a["palm_link"], u.base_link)[:3, 3] - a["target"])))
    fk_err = np.array(fk_err) if fk_err else np.zeros(1)
    frac = {k: float(np.mean(out == k)) for k in ("reachable", "unreachable", "unknown", "numerical_failure")}
    ok_calls = calls[out == "reachable"]
    within5 = float(np.mean(ok_calls <= 5)) if len(ok_calls) else float("nan")
    summary = {
        "samples": n, "runs": len(rows), "failed_runs": len(bad), "fractions": frac,
        "reachable_within_5_sdp": within5, "median_sdp_reachable": float(np.median(ok_calls)) if len(ok_calls) else None,
        "mean_time": float(times.mean()), "median_time": float(np.median(times)),
        "yourdfpy_fk_max_error": float(fk_err.max()), "yourdfpy_fk_verified": int((fk_err <= 1e-4).sum()),
        "mean_time_by_outcome": {k: float(times[out == k].mean()) for k in frac if (out == k).any()},
        "nonlinear": {"starts": 5, "reached_reachable": int((nl & (out == "reachable")).sum()),
                      "reached_unknown": int((nl & (out == "unknown")).sum()), "unknown": int((out == "unknown").sum()),
                      "reached_unreachable": int((nl & (out == "unreachable")).sum()),
                      "reached_unreachable_cases": tol_cases,
                      "contradictions": int(sum(c["min_residual"] <= 1e-9 for c in tol_cases)),
                      "missed_reachable": int((~nl & (out == "reachable")).sum()),
                      "mean_time": float(np.nanmean(nl_t))},
    }
    outdir = Path(args.out)
    write_json_atomic(outdir / "reach_map_summary.json", summary)
    plot_reach_map(outdir / "reach_map.png", T, out, calls,
                   title=f"IRB140 + hand, {n} palm targets: " + ", ".join(f"{100 * v:.1f} % {k}" for k, v in frac.items() if v))
    s = summary["nonlinear"]
    lines = ["# Reachability map of the IRB140 + 3-finger hand (BMI IK, eq. 18-21)", "",
             f"{n} palm-centre targets uniform in the box [0.5, 1.1] x [-0.3, 0.3] x [0.1, 0.7] m (base frame), "
             f"{len(rows)} runs through the experiment runner (`python scripts/reach_map.py`, joblib, "
             "2 cores, clarabel). Each query: Algorithm 1, 15 iterations per attempt, up to 4 attempts "
             "(the first without randomization, the others with it).", "",
             "| outcome | fraction | mean time per query (s) |", "|---|---|---|"]
    for k, v in frac.items():
        if (out == k).any():
            lines.append(f"| {k} | {100 * v:.2f} % | {summary['mean_time_by_outcome'][k]:.3f} |")
    lines += ["", f"Mean time per query {summary['mean_time']:.3f} s (median {summary['median_time']:.3f} s); "
              "the paper: 0.25 s with MOSEK on an Intel i7.",
              f"Reachable answers within 5 SDP calls: {100 * within5:.1f} % (the paper: 81.36 %); median "
              f"{summary['median_sdp_reachable']:.0f} calls (the trace heuristic counts as one).", "",
              f"Every reachable answer re-checked by yourdfpy's forward kinematics: {summary['yourdfpy_fk_verified']} "
              f"of {int((out == 'reachable').sum())} within 1e-4 m (max error {summary['yourdfpy_fk_max_error']:.1e} m).",
              "", "## Nonlinear cross-check (scipy least squares, 5 random starts, same targets)", "",
              f"* reached {s['reached_reachable']} of the {int((out == 'reachable').sum())} targets we found reachable "
              f"(missed {s['missed_reachable']});",
              f"* reached {s['reached_unknown']} of the {s['unknown']} targets we left `unknown`;",
              f"* reached within its 1e-4 m tolerance {s['reached_unreachable']} of the {int((out == 'unreachable').sum())} "
              "targets we proved unreachable; polished to their minimal residual, these lie "
              + (", ".join(f"{c['min_residual']:.1e}" for c in tol_cases) or "-")
              + f" m beyond the reachable set (exactly unreachable, the proof stands): {s['contradictions']} "
              "contradictions (minimal residual <= 1e-9 m; must be 0);",
              f"* mean time {s['mean_time']:.3f} s per target.", "", "![map](reach_map.png)", ""]
    write_text_atomic(outdir / "reach_map.md", "\n".join(lines))
    print("\n".join(lines))
    return 0 if s["contradictions"] == 0 and not bad else 1


if __name__ == "__main__":
    sys.exit(main())
