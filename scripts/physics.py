"""Does the certified optimum really hold more than the alternatives? MuJoCo decides.

For the paper prism (n = 429, W_R of eq. 12: 64 vertices, mu = 0.3) and two YCB scans (mustard bottle
and power drill: 300 uniform samples, normals smoothed over 5 mm, a 5 N weight with its centre of mass
anywhere in a 1 cm ball around the mesh centroid: 8 vertices, mu = 0.5), 3 fingers, three grasps: the
certified optimum (method ``fast``), a random feasible grasp and the worst of 200 sampled feasible grasps
(seeded). Each is simulated twice with :func:`rexfs.physics.check`:

* with its own plan (Subproblem 2's forces at each vertex): hold rate, largest slip and drift, MuJoCo's
  forces against ours, and the negative controls (friction x 0.5, wrench x 1.5, sign flipped);
* at the certified optimum's force budget rho*: every finger's planned force scaled down to at most rho*
  at each vertex (the same hand for every grasp): hold rate and the smallest and median, over the
  vertices, of the largest wrench scale that still holds (bisection).

A control of the certified optimum that holds at some vertex (its forces sit on the friction cones, so
every control must slip), a certified optimum that slips with its own plan or at its budget, or an
alternative that holds more vertices than the optimum at the budget fails the run (exit 1, nothing
written). An alternative's controls may hold (a grasp squeezing far harder than needed resists a
flipped or larger wrench too): they are reported, flagged in the table.

    python scripts/physics.py --out results   # the committed results/physics.md (minutes)
    python scripts/physics.py                 # into a temporary folder
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _ycb import ycb_meshes
from _outputs import RESULTS, fail, output_dir

from rexfs import solve
from rexfs.config.search import parse_config
from rexfs.io import write_text_atomic
from rexfs.physics import Settings, check
from rexfs.physics.simulate import HOLD_SLIP, MAX_CREEP
from rexfs.search.common import evaluate

SCRIPT = "physics.py"
PRISM = {"name": "paper prism", "object": {"type": "paper_prism"}, "sampling": {"cells": [13, 7]},
         "task": {"type": "paper_box"}, "grasp": {"fingers": 3, "mu": 0.3}}
SAMPLES = 200


def mesh_doc(name: str, path: Path, centroid) -> dict:
    return {"name": name, "object": {"type": "mesh", "file": str(path)},
            "sampling": {"method": "uniform", "count": 300, "seed": 0, "margin": 0.003, "normal_smoothing": 0.005},
            "task": {"type": "gravity", "weight": [0.0, 0.0, -5.0], "region": "ball", "size": 0.01,
                     "com": [float(c) for c in centroid]}, "grasp": {"fingers": 3, "mu": 0.5}}


def sampled(problem, rng, count: int) -> list:
    """``count`` random feasible combinations (Subproblem 1 solved at every vertex), with their rho."""
    out, tries = [], 0
    while len(out) < count and tries < 50 * count:
        tries += 1
        combo = sorted(rng.choice(problem.candidates.n, problem.fingers, replace=False).tolist())
        ev = evaluate(problem, combo, total=False)
        if ev.status == "optimal":
            out.append((ev.rho, combo))
    return out


def simulate(problem, contacts, mesh, rho_star):
    own = check(problem, contacts, mesh=mesh, scales=False, survival=False)
    ev = evaluate(problem, contacts, total=False)
    push = np.minimum(1.0, rho_star / ev.rho_per_vertex)
    budget = check(problem, contacts, mesh=mesh, survival=False, controls=False, push=push)
    return own, budget, ev.rho


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="output folder (default: a new temporary folder)")
    args = ap.parse_args(argv)
    out = output_dir(SCRIPT, args.out, RESULTS, canonical=True)
    docs = [PRISM] + [mesh_doc(*m) for m in ycb_meshes(SCRIPT, ("mustard_bottle", "power_drill"))]
    rows, bad = [], []
    for doc in docs:
        cfg = parse_config(doc, source=f"{SCRIPT}:{doc['name']}", base_dir=Path("."))
        problem, mesh = cfg.problem, cfg.problem.geometry.to_trimesh()
        best = solve(problem, "fast")
        pool = sampled(problem, np.random.default_rng(0), SAMPLES)
        grasps = [("certified optimum", list(best.contacts)), ("random feasible", pool[0][1]),
                  (f"worst of {len(pool)} sampled", max(pool)[1])]
        for label, contacts in grasps:
            t = time.perf_counter()
            own, budget, rho = simulate(problem, contacts, mesh, best.rho)
            so, sb = own.summary(), budget.summary()
            secs = time.perf_counter() - t
            print(f"{doc['name']} {label} {contacts}: rho {rho:.4g}, own plan {so['held']}/{so['vertices']}, "
                  f"budget {sb['held']}/{sb['vertices']} scale {sb['smallest_largest_scale']} ({secs:.0f} s)",
                  file=sys.stderr)
            if so["controls_held"] and label == "certified optimum":
                bad.append(f"{doc['name']} {label}: control(s) held: {so['controls_held']}")
            if label == "certified optimum" and (so["held"] < so["vertices"] or sb["held"] < sb["vertices"]):
                bad.append(f"{doc['name']}: the certified optimum slipped")
            rows.append((doc["name"], label, contacts, rho, so, sb, own.collision, secs))
        opt = [r for r in rows if r[0] == doc["name"]]
        if any(r[5]["held"] > opt[0][5]["held"] for r in opt[1:]):
            bad.append(f"{doc['name']}: an alternative holds more vertices than the optimum at its budget")
    if bad:
        fail(SCRIPT, "; ".join(bad))
    st = Settings().to_dict()
    md = ["# The certified optimum against the alternatives, in MuJoCo", "",
          "`python scripts/physics.py --out results`. 3 fingers. Prism: the paper's (n = 429, W_R of eq. 12: 64 "
          "vertices, mu = 0.3, unitless). YCB scans: 300 uniform samples, normals smoothed over 5 mm, a 5 N weight "
          "with its centre of mass anywhere in a 1 cm ball around the mesh centroid (8 vertices), mu = 0.5 (rho in N). "
          f"Grasps: the certified optimum (`fast`), the first of {SAMPLES} random feasible combinations (seed 0) and "
          "the worst of them.", "",
          "**Model** (`rexfs/physics/`): the object a free body (mass 1 in the unit scaling, inertia from trimesh at "
          "uniform density), each finger a sphere on a slide joint along its contact normal pushing with the planned "
          "normal force (a motor), every tangential force MuJoCo's own friction (condim 3, elliptic cone); collision "
          "with the object's convex hull where the contact lies on it with the planned normal (the prism), else with "
          "a tangent pad at the planned point and normal (the scans' smoothed normals). Each W_R vertex is ramped in "
          f"with the forces over {st['ramp']} s and held {st['hold']} s; the grasp holds while no contact slips "
          f"(the tangential displacement of the object's material point at a contact) more than {HOLD_SLIP:g} of "
          f"the object's size and the slip has stopped growing (slower than {MAX_CREEP:g} of the size per second, "
          f"times the vertex's largest normal force where it exceeds 1 in the unit scaling, over the hold's last "
          f"{st['creep_window']} s); the drift (displacement + size x rotation, which includes the fingers sinking into "
          "MuJoCo's soft contacts, growing with the force) is reported beside it.", "",
          f"**Settings**: timestep {st['timestep']} s, {st['integrator']}, {st['solver']} solver ({st['iterations']} "
          f"iterations, tolerance {st['tolerance']:g}), cone {st['cone']}, impratio {st['impratio']:g}, noslip "
          f"iterations {st['noslip']}, solref {st['solref']}, solimp {st['solimp']}, gravity off (W_R holds the loads).",
          "",
          "**Own plan**: each grasp pushed with its own Subproblem 2 forces. **At budget rho\\***: every planned "
          "force of a vertex scaled down so that the largest is at most the certified optimum's rho (the same hand "
          "for every grasp); *largest scale*: the smallest and the median over the vertices of the largest wrench "
          "scale that still holds (bisection, 1/128; 0: the vertex slips even without its wrench, the scaled-down "
          "normal forces alone unbalanced). Controls (own plan): friction x 0.5, wrench x 1.5, wrench sign flipped: "
          "vertices slipped.", "",
          "| object | grasp | contacts | rho | collision | own plan: held | largest slip, drift | force error / rho | "
          "controls slipped (x0.5 mu, x1.5, sign) | at budget rho*: held | largest scale: smallest, median | "
          "time (s) |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for o, label, c, rho, so, sb, col, secs in rows:
        ctl = " / ".join(f"{v}" for v in so["controls_slipped"].values())
        ctl += f" of {so['vertices']}" + (" (**flagged**: a control held)" if so["controls_held"] else "")
        fe = "-" if so["force_error"] is None else f"{so['force_error']:.1e}"
        drift = "-" if so["largest_drift_held"] is None else \
            f"{so['largest_slip_held']:.1e}, {so['largest_drift_held']:.1e}"
        md.append(f"| {o} | {label} | {', '.join(map(str, c))} | {rho:.4g} | {', '.join(col)} | "
                  f"{so['held']}/{so['vertices']} | {drift} | {fe} | {ctl} | "
                  f"{sb['held']}/{sb['vertices']} ({sb['hold_rate']:.0%}) | {sb['smallest_largest_scale']:.3f}, "
                  f"{sb['median_largest_scale']:.3f} | "
                  f"{secs:.0f} |")
    md += ["", "Largest slip, drift and force error: over the vertices that held (fractions of the object's size and "
           "of the grasp's rho). Timings measured on a shared, loaded machine (2 cores, 6 other jobs)."]
    write_text_atomic(out / "physics.md", "\n".join(md) + "\n")
    print(f"wrote {out / 'physics.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
