"""Grasp-quality optimization on a sphere (sec. 4.3 / Fig. 15-17 of Dai-Majumdar-Tedrake).

Three contacts on the unit sphere (mu = 0.5, 4-edge linearized cones, Q_w = I) start at 0, 60 and 150
degrees on the equator; rexfs.closure.q1_sos.optimize_sphere_grasp spreads them, once by joint trust-region
steps (default) and once by Algorithm 2 (bilinear alternation), side by side. Writes
q1_sphere.md and q1_sphere.png (SOS bound and exact Q1 per iteration) into ``--out`` (default: a
new temporary folder; ``results`` only with the committed study's 60 outer iterations, see
scripts/_outputs.py).

Usage: python scripts/q1_sphere.py --out results        # the committed results/q1_sphere.md
       python scripts/q1_sphere.py --max-outer 2        # a quick look (a temporary folder)
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from rexfs.io import write_text_atomic
from rexfs.closure.q1_sos import optimize_sphere_grasp, sos_q1_bound, sphere_wrenches
from rexfs.closure.quality import hull_q1
from _outputs import RESULTS, output_dir

SCRIPT = "q1_sphere.py"

MU, N_EDGES = 0.5, 4
START_DEG = (0.0, 60.0, 150.0)


def equator(deg):
    a = np.radians(deg)
    return np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])


def even_reference():
    """The 120-degree arrangement on the equator with the default cone frames (one cone phase)."""
    from rexfs.spatial import tangent_frame  # noqa: PLC0415
    P = equator([0.0, 120.0, 240.0])
    U, W = map(np.array, zip(*(tangent_frame(p) for p in P)))
    V = sphere_wrenches(P, U, W, MU, N_EDGES)
    return sos_q1_bound(V).r, hull_q1(V).q1


def write_png(path: Path, runs, ref):
    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for (name, res, _), color in zip(runs, ("C0", "C1")):
        it = [h.iteration for h in res.history]
        ax.plot(it, [h.exact_q1 for h in res.history], "o-", ms=4, color=color, label=f"{name}: exact Q1 (qhull)")
        ax.plot(it, [h.sos_bound for h in res.history], "s--", ms=3, color=color, alpha=0.6,
                label=f"{name}: SOS lower bound (28a-b)")
    ax.axhline(ref[1], color="gray", lw=0.8, ls=":", label="exact Q1, 120-degree grasp")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("accepted move (count)")
    ax.set_ylabel("Q1 (N, per 1 N of contact force)")
    ax.set_title("3 contacts on a sphere (mu=0.5, 4-edge cones)")
    fig.legend(loc="outside lower center", ncol=2, fontsize=7)
    fd, tmp = tempfile.mkstemp(suffix=".png", dir=path.parent)
    os.close(fd)
    fig.savefig(tmp, dpi=110)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def table(res, ref):
    lines = ["| move | SOS bound | exact Q1 | gap | pairwise angles in grasp plane (deg) | status | SDPs | t (s) |",
             "|---|---|---|---|---|---|---|---|"]
    for h in res.history:
        lines.append(f"| {h.iteration} | {h.sos_bound:.5f} | {h.exact_q1:.5f} | {h.exact_q1 - h.sos_bound:.2e} | "
                     f"{', '.join(f'{a:.1f}' for a in h.angles)} | {h.bmi_status or '-'} | {h.sdp_calls} | "
                     f"{h.time:.1f} |")
    last = res.history[-1]
    lines += ["", f"Final: SOS bound {last.sos_bound:.5f}, exact Q1 {last.exact_q1:.5f} "
              f"({100 * last.exact_q1 / ref[1]:.1f} % of the 120-degree grasp's), angles "
              f"{', '.join(f'{a:.2f}' for a in last.angles)} deg; {res.sdp_calls} SDP solves, "
              f"{res.rejected} rejected moves. Stop: {res.message}.", ""]
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-outer", type=int, default=60)
    ap.add_argument("--out", help="output folder (default: a new temporary folder)")
    args = ap.parse_args(argv)
    out = output_dir(SCRIPT, args.out, RESULTS, args.max_outer == 60, f"--max-outer {args.max_outer}")
    runs = []
    for name, method in (("joint steps", "joint"), ("Algorithm 2", "alternation")):
        t0 = time.perf_counter()
        res = optimize_sphere_grasp(equator(START_DEG), MU, N_EDGES, method=method, max_outer=args.max_outer,
                                    rel_tol=1e-4)
        runs.append((name, res, time.perf_counter() - t0))
    ref = even_reference()
    lines = ["# Q1 optimization of a 3-contact grasp on a sphere", "",
             f"Unit sphere, mu = {MU}, {N_EDGES}-edge linearized cones, Q_w = I. Start: contacts at "
             f"{', '.join(f'{d:g}' for d in START_DEG)} degrees on the equator. Command: "
             "`python scripts/q1_sphere.py` (clarabel, one core).", "",
             f"120-degree arrangement (equator, default cone frames): SOS bound {ref[0]:.5f}, exact Q1 {ref[1]:.5f}.",
             "", "| method | time (s) | SDP solves | final SOS bound | final exact Q1 | final angles (deg) |",
             "|---|---|---|---|---|---|"]
    for name, res, total in runs:
        lines.append(f"| {name} | {total:.1f} | {res.sdp_calls} | {res.sos_bound:.5f} | {res.exact_q1:.5f} | "
                     f"{', '.join(f'{a:.1f}' for a in res.history[-1].angles)} |")
    lines += ["", "The paper reports 172 s with MOSEK for its bilinear alternation (Fig. 15-17).",
              "*Joint steps* (`method = \"joint\"`, default) move the SOS multipliers and the contacts together: "
              "one SDP on the BMI linearized at the current grasp, contacts turned rigidly with their cones, "
              "trust region on the rotation; each move is re-certified exactly by step 1 (the table's SOS "
              "bound is always the certificate of the grasp shown). *Algorithm 2* keeps the multipliers fixed "
              "in step 2 and stalls where the best multipliers change with the contacts.", ""]
    for name, res, _ in runs:
        lines += [f"## {name}", ""] + table(res, ref)
    write_text_atomic(out / "q1_sphere.md", "\n".join(lines))
    write_png(out / "q1_sphere.png", runs, ref)
    print("\n".join(lines))
    print(f"wrote {out / 'q1_sphere.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
