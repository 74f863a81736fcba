"""Optimality certificates of the fast search, written next to ``result.json``.

A certificate holds everything an independent checker (:mod:`rexfs.verify`) needs:

* the problem: candidates (points, outward normals, mu; with their SHA-256), contact model,
  W_R's vertices and moment origin, the number of fingers;
* the claim: status, rho, contacts, the ranked top K, the relative tolerance;
* ``duals``: the dual vectors y (unit rows, h(y) > 0) whose support bounds
  ``rho_N >= max_k h(y_k) / S_N(y_k)`` prove that no other combination beats the claim;
* ``incumbents``: for each claimed combination and each vertex of W_R, the primal forces (an upper
  bound: they balance the vertex within the cones) and Subproblem 2's dual (the matching lower bound);
* ``rho_cap``: a lower bound above ``rho_cap * max_j |w_j|`` counts as "no finite force suffices";
* ``solver_decided``: combinations that an exact Subproblem 2 ruled out (infeasible, or above the
  incumbent) at one vertex but the pool's bound alone does not (an inexact Farkas ray; the soft
  finger's support is an upper bound); the verifier re-solves those with its own SOCP.
"""

from __future__ import annotations

import numpy as np

from . import __version__

FORMAT = "rexfs-certificate/1"


def build_certificate(problem, result, engine, tol: float, evaluations) -> dict:
    c = problem.candidates
    W = problem.wrench_set
    top = result.extra.get("top") or ([{"rank": 1, "rho": result.rho, "contacts": list(result.contacts)}]
                                      if result.rho is not None else [])
    incumbents = []
    for ev in evaluations:
        per = []
        for j in range(len(W.vertices)):
            entry = {"rho": float(ev.rho_per_vertex[j]), "forces": ev.forces[j].tolist(),
                     "dual": ev.duals[j].tolist()}
            if ev.torsions is not None:
                entry["torsions"] = ev.torsions[j].tolist()
            per.append(entry)
        incumbents.append({"contacts": [int(i) for i in ev.contacts], "rho": float(ev.rho), "per_vertex": per})
    return {
        "format": FORMAT,
        "rexfs_version": __version__,
        "claim": {"status": result.status, "rho": result.rho, "contacts": [int(i) for i in result.contacts],
                  "top": [{"rho": float(t["rho"]), "contacts": [int(i) for i in t["contacts"]]} for t in top],
                  "tolerance": tol},
        "problem": {"fingers": problem.fingers, "contact_model": problem.contact.kind,
                    "torsional_mu": problem.contact.torsional_mu,
                    "candidates_digest": c.digest(), "points": c.points.tolist(), "normals": c.normals.tolist(),
                    "mu": c.mu.tolist(), "wrench_vertices": W.vertices.tolist(), "origin": W.origin.tolist()},
        "rho_cap": float(engine.rho_cap),
        "duals": np.asarray(engine.pool.Y).tolist(),
        "incumbents": incumbents,
        "solver_decided": list(engine.st.solver_decided),
    }
