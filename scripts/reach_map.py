"""Reachability map of the built-in IRB140 + hand (Dai-Majumdar-Tedrake sec. 4.2, Fig. 13-14).

Runs `configs/robot/reach_map.sweep.toml` (10,000 palm-centre targets in a 0.6 m cube, 20 runs of
500) through the experiment runner (joblib processes; resumable), then merges the parts:
fractions reachable / proved unreachable / unknown, the SDP-call histogram of the reachable ones,
time per query, and the nonlinear cross-check (scipy least squares from 5 random starts on the same
targets): how many `unknown` it reaches and that it never reaches a target proved unreachable
(both use the same tolerance, rexfs.robots.ik.POS_TOL: such a target is a contradiction).
Writes reach_map.md, reach_map.png and reach_map_summary.json into ``--out`` (default: a new
temporary folder; ``results`` only for the 10,000 samples, see scripts/_outputs.py), the run
folders into ``--runs`` (default ``<out>/reach_map_runs``, resumable). A failed run or a
contradiction fails the map: exit 1, nothing written but the runs.

Usage: python scripts/reach_map.py --out results [--jobs N]   # the committed results/reach_map.md
       python scripts/reach_map.py --samples 40              # a quick look (a temporary folder)
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from rexfs.experiments.runner import run_sweep
from rexfs.io import write_json_atomic, write_text_atomic
from rexfs.robots.ik import POS_TOL
from rexfs.status import ERROR, INTERRUPTED, TIMEOUT
from rexfs.viz.robot import plot_reach_map
from _outputs import RESULTS, ROOT, fail, output_dir

SCRIPT = "reach_map.py"
SWEEP = ROOT / "configs" / "robot" / "reach_map.sweep.toml"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=-1)
    ap.add_argument("--samples", type=int, default=None, help="override the 10,000 (e.g. a quick look)")
    ap.add_argument("--runs", help="run folders (resumable; default <out>/reach_map_runs)")
    ap.add_argument("--out", help="output folder (default: a new temporary folder)")
    args = ap.parse_args(argv)
    outdir = output_dir(SCRIPT, args.out, RESULTS, args.samples is None, f"--samples {args.samples}")
    runs = Path(args.runs) if args.runs else outdir / "reach_map_runs"
    sweep = SWEEP
    if args.samples:
        tmp = Path(tempfile.mkdtemp())
        base = (SWEEP.parent / "reach_map.toml").read_text().replace("samples = 10000", f"samples = {args.samples}")
        (tmp / "reach_map.toml").write_text(base)
        (tmp / "reach_map.sweep.toml").write_text(SWEEP.read_text())
        sweep = tmp / "reach_map.sweep.toml"
    rows = run_sweep(sweep, runs, jobs=args.jobs)
    bad = [r for r in rows if r["status"] in (TIMEOUT, INTERRUPTED, ERROR)]  # runs that did not finish
    answers = []
    for r in rows:
        f = runs / r["folder"] / "result.json"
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
    # the cross-check's "reached" (within POS_TOL) against our proofs (no posture within POS_TOL)
    contradictions = [{"index": a["index"], "target": a["target"], "residual": a["nonlinear"]["residual"]}
                      for a in answers if a["outcome"] == "unreachable" and a.get("nonlinear", {}).get("reached")]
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
                      "tolerance": POS_TOL, "contradictions": len(contradictions),
                      "contradiction_cases": contradictions,
                      "missed_reachable": int((~nl & (out == "reachable")).sum()),
                      "mean_time": float(np.nanmean(nl_t))},
    }
    if bad or contradictions:
        fail(SCRIPT, f"{len(bad)} failed runs, {len(contradictions)} targets proved unreachable that least "
                     f"squares reached within {POS_TOL:g} m; nothing written (runs in {runs})")
    write_json_atomic(outdir / "reach_map_summary.json", summary)
    plot_reach_map(outdir / "reach_map.png", T, out, calls,
                   title=f"IRB140 + hand, {n} palm targets: " + ", ".join(f"{100 * v:.1f} % {k}" for k, v in frac.items() if v))
    s = summary["nonlinear"]
    lines = ["# Reachability map of the IRB140 + 3-finger hand (BMI IK, eq. 18-21)", "",
             f"{n} palm-centre targets uniform in the box [0.5, 1.1] x [-0.3, 0.3] x [0.1, 0.7] m (base frame), "
             f"{len(rows)} runs through the experiment runner (`python scripts/reach_map.py --out results`, joblib, "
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
              f"* reached {s['contradictions']} of the {int((out == 'unreachable').sum())} targets we proved "
              f"unreachable (must be 0: both answers use the same {POS_TOL:g} m tolerance, and `unreachable` "
              "proves that no posture comes that close);",
              f"* mean time {s['mean_time']:.3f} s per target.", "", "![map](reach_map.png)", ""]
    write_text_atomic(outdir / "reach_map.md", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
