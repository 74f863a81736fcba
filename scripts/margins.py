"""The price of robustness: the certified rho of each object against each margin (friction, load, normal tolerance).

For the paper prism (n = 105, W_R of eq. 12, mu = 0.3) and two YCB scans (mustard bottle and master
chef can, 150 uniform samples with smoothed normals, a 5 N weight with its centre of mass anywhere in
a 1 cm ball, mu = 0.5), 3 fingers, the certified optimum (method ``fast``) with no margin, then with
each margin alone -- ``friction_margin``, ``load_margin``, ``normal_tolerance_deg`` -- and all three
together. Checks the identities the margins must obey (a load margin multiplies rho by exactly 1 + d
with the same contacts; a friction margin equals the nominal search with mu (1 - d)) and that no
margin lowers rho; a violation fails the run (exit 1, nothing written).

Then each certified grasp is simulated in MuJoCo (:func:`rexfs.physics.check`, the model of
``rexfs simulate``): the smallest friction factor at which it holds at every W_R vertex, at the
certified load ``1 + load_margin``, and the largest load factor, at the certified friction
``1 - friction_margin`` (bisections of 1/128 over all vertices, with the plan's forces). A grasp that
survives less than it was certified for (``mu_eff / mu`` of its contacts, ``1 + load_margin``, within
two bisection steps) fails the run too.

    python scripts/margins.py --out results   # the committed results/margins.md (minutes)
    python scripts/margins.py                 # into a temporary folder
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
import time
from pathlib import Path

from _ycb import ycb_meshes
from _outputs import RESULTS, fail, output_dir

from rexfs import solve
from rexfs.config.search import parse_config
from rexfs.io import write_text_atomic
from rexfs.physics import check
from rexfs.physics.model import Settings
from rexfs.physics.simulate import HOLD_SLIP, MAX_CREEP

SCRIPT = "margins.py"
PRISM = {"name": "prism", "object": {"type": "paper_prism"}, "sampling": {"cells": [7, 3]},
         "task": {"type": "paper_box"}, "grasp": {"fingers": 3, "mu": 0.3}}
GRAVITY = {"type": "gravity", "weight": [0.0, 0.0, -5.0], "region": "ball", "size": 0.01}
MARGINS = [("none", {}), ("friction 0.1", {"grasp.friction_margin": 0.1}), ("friction 0.2", {"grasp.friction_margin": 0.2}),
           ("load 0.05", {"task.load_margin": 0.05}), ("load 0.2", {"task.load_margin": 0.2}),
           ("normal 2 deg", {"grasp.normal_tolerance_deg": 2.0}), ("normal 5 deg", {"grasp.normal_tolerance_deg": 5.0}),
           ("all: 0.1, 0.05, 2 deg", {"grasp.friction_margin": 0.1, "task.load_margin": 0.05,
                                      "grasp.normal_tolerance_deg": 2.0})]


def mesh_doc(name: str, path: Path, centroid) -> dict:
    return {"name": name, "object": {"type": "mesh", "file": str(path)},
            "sampling": {"method": "uniform", "count": 150, "seed": 0, "margin": 0.003, "normal_smoothing": 0.005},
            "task": {**GRAVITY, "com": [float(c) for c in centroid]}, "grasp": {"fingers": 3, "mu": 0.5}}


def with_margins(doc: dict, margins: dict) -> dict:
    out = copy.deepcopy(doc)
    for dotted, value in margins.items():
        section, key = dotted.split(".")
        out.setdefault(section, {})[key] = value
    return out


def certified(doc: dict):
    cfg = parse_config(doc, source=f"{SCRIPT}:{doc['name']}", base_dir=Path("."))
    t = time.perf_counter()
    r = solve(cfg.problem, "fast")
    return r, time.perf_counter() - t, cfg


def survival(cfg, contacts) -> tuple[dict, float]:
    """The simulated survival of a certified grasp (module docstring) and the mu factor it was certified
    for (the least ``mu_eff / mu`` over its contacts)."""
    idx = list(contacts)
    s = check(cfg.problem, idx, nominal=cfg.nominal, margins=cfg.margins, mesh=cfg.problem.geometry.to_trimesh(),
              scales=False, controls=False).survival
    return s, float((cfg.problem.candidates.mu[idx] / cfg.nominal.candidates.mu[idx]).min())


def _factor(x) -> str:
    return "-" if x is None else f"{x:.4f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="output folder (default: a new temporary folder)")
    args = ap.parse_args(argv)
    out = output_dir(SCRIPT, args.out, RESULTS, canonical=True)
    docs = [PRISM] + [mesh_doc(*m) for m in ycb_meshes(SCRIPT, ("mustard_bottle", "master_chef_can"))]
    rows, bad = [], []
    for doc in docs:
        base = None
        for label, margins in MARGINS:
            r, secs, cfg = certified(with_margins(doc, margins))
            print(f"{doc['name']} {label}: {r.status} rho={r.rho} {list(r.contacts)} ({secs:.2f} s)", file=sys.stderr)
            if r.status != "optimal":
                bad.append(f"{doc['name']} {label}: {r.status}")
                continue
            if base is None:
                base = r
            elif r.rho < base.rho * (1 - 1e-9):
                bad.append(f"{doc['name']} {label}: rho {r.rho:.6g} below the nominal {base.rho:.6g}")
            load = margins.get("task.load_margin")
            if load is not None and len(margins) == 1 and not (
                    math.isclose(r.rho, (1 + load) * base.rho, rel_tol=1e-6) and list(r.contacts) == list(base.contacts)):
                bad.append(f"{doc['name']} {label}: rho {r.rho:.6g} is not {(1 + load):g} x {base.rho:.6g}")
            fric = margins.get("grasp.friction_margin")
            if fric is not None and len(margins) == 1:
                ref, _, _ = certified(with_margins(doc, {"grasp.mu": doc["grasp"]["mu"] * (1 - fric)}))
                if not (math.isclose(r.rho, ref.rho, rel_tol=1e-6) and list(r.contacts) == list(ref.contacts)):
                    bad.append(f"{doc['name']} {label}: rho {r.rho:.6g} differs from mu x {1 - fric:g}: {ref.rho:.6g}")
            sv, mu_cert = survival(cfg, r.contacts)
            load_cert, res = 1 + margins.get("task.load_margin", 0.0), sv["resolution"]
            print(f"  survives mu x {sv['smallest_mu_factor']} at load x {sv['at_load_factor']:g}, load x "
                  f"{sv['largest_load_factor']:.4g} at mu x {sv['at_mu_factor']:g}", file=sys.stderr)
            if sv["smallest_mu_factor"] is None or sv["smallest_mu_factor"] > mu_cert + 2 * res \
                    or sv["largest_load_factor"] is None or sv["largest_load_factor"] < load_cert - 2 * res:
                bad.append(f"{doc['name']} {label}: simulated survival {sv} below the certified mu x {mu_cert:.4g}, "
                           f"load x {load_cert:g}")
            st = sv["statics"]
            if st["smallest_mu_factor"] is not None and sv["smallest_mu_factor"] is not None and \
                    sv["smallest_mu_factor"] < st["smallest_mu_factor"] - res:
                bad.append(f"{doc['name']} {label}: simulated to hold at mu x {sv['smallest_mu_factor']:.4g}, below "
                           f"statics' {st['smallest_mu_factor']:.4g}")
            if st["largest_load_factor"] is not None and sv["largest_load_factor"] is not None and \
                    sv["largest_load_factor"] > st["largest_load_factor"] + res:
                bad.append(f"{doc['name']} {label}: simulated to hold load x {sv['largest_load_factor']:.4g}, above "
                           f"statics' {st['largest_load_factor']:.4g}")
            rows.append((doc["name"], label, r.rho, r.rho / base.rho, list(r.contacts), secs, sv, mu_cert))
    if bad:
        fail(SCRIPT, "; ".join(bad))
    md = ["# The price of robustness: certified rho against each margin", "",
          "`python scripts/margins.py --out results`. 3 fingers, method `fast`, every value a certified optimum. "
          "Prism: the paper's (n = 105, W_R of eq. 12, mu = 0.3, unitless). YCB scans: 150 uniform samples, "
          "normals smoothed over 5 mm, a 5 N weight whose centre of mass lies anywhere in a 1 cm ball around the "
          "mesh centroid, mu = 0.5 (rho in N). Checked: a load margin d gives exactly (1 + d) rho with the same "
          "contacts; a friction margin d equals the search with mu (1 - d); no margin lowers rho.", "",
          "**Simulated survival** (MuJoCo, the model of `rexfs simulate`, `rexfs/physics/`; results/physics.md "
          "states its settings): each certified grasp pushed with its own plan (Subproblem 2 of the problem it was "
          "certified for) at every W_R vertex; *mu x*: the smallest factor of the nominal friction at which every "
          "vertex holds, at the certified load (1 + load margin); *load x*: the largest factor of the nominal W_R "
          "that every vertex holds, at the certified friction (1 - friction margin), looked for from the certified "
          "load up (the committed forces of the certified load need not balance a smaller wrench inside the cones); "
          "bisections of 1/128 (of the certified load for the load factor; the factor just past each slipped). *certified mu x*: the least mu_eff / mu of the grasp's contacts "
          "(friction margin and normal tolerance). *statics*: the limits of statics at the same pushed normal forces "
          "(`rexfs/physics/statics.py`, a cone program per vertex): no smaller friction factor and no larger load "
          "factor can hold every vertex, whatever tangential forces MuJoCo picks. A vertex holds when its contacts "
          f"slip less than {HOLD_SLIP:g} of the object's size and have stopped creeping (below {MAX_CREEP:g} of it "
          f"per second, times the vertex's largest normal force where it exceeds 1 in the unit scaling, over the "
          f"hold's last {Settings().creep_window:g} s). Checked: every grasp survives what it was certified for (within two bisection "
          "steps) and no survival lies beyond statics' limits (by more than one).", "",
          "| object | margin | rho | rho / nominal | contacts | search (s) | certified mu x | survives mu x | "
          "statics: mu x | survives load x | statics: load x |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    md += [f"| {o} | {lab} | {rho:.6g} | {ratio:.4f} | {', '.join(map(str, c))} | {s:.2f} | {mc:.4f} | "
           f"{sv['smallest_mu_factor']:.4f} (at load x {sv['at_load_factor']:g}) | "
           f"{_factor(sv['statics']['smallest_mu_factor'])} | "
           f"{sv['largest_load_factor']:.4f} (at mu x {sv['at_mu_factor']:g}) | "
           f"{_factor(sv['statics']['largest_load_factor'])} |"
           for o, lab, rho, ratio, c, s, sv, mc in rows]
    write_text_atomic(out / "margins.md", "\n".join(md) + "\n")
    print(f"wrote {out / 'margins.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
