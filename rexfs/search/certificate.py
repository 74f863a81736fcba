"""Optimality certificates of the fast search, written next to ``result.json``.

A certificate is **evidence only**; it states no claim and no problem. The claim (status, rho,
contacts, the ranked top K) is ``result.json``'s, and the problem (candidates, mu, contact model,
fingers, W_R, tolerance) is rebuilt by :mod:`rexfs.search.verify` from the run folder's ``config.toml``. The
evidence, all in the problem's own units:

* ``duals``: dual vectors y whose support bounds ``rho_N >= max_k h(y_k) / S_N(y_k)`` (REFS eq. 8's
  dual, :mod:`rexfs.search.support`) prove that no other combination beats the claim;
* ``incumbents``: for each claimed combination and each vertex of W_R, in vertex order, the primal
  forces (an upper bound: they balance the vertex inside the cones) and Subproblem 2's dual (the
  matching lower bound), plus the torsions of contact models that have one (soft fingers);
* ``solver_decided``: combinations that an exact Subproblem 2 ruled out (infeasible, or above the
  incumbent) at one vertex where the pool's bound alone does not (an inexact Farkas ray; the soft
  finger's support is an upper bound); the verifier re-solves those with its own SOCP.
"""

from __future__ import annotations

import numpy as np

from .._version import __version__

FORMAT = "rexfs-certificate/2"


def build_certificate(result, engine, scaling, evaluations) -> dict:
    """The evidence of a finished fast search (``engine`` None: W_R = {0}, nothing to bound)."""
    incumbents = []
    for ev in evaluations:
        per = []
        for j in range(len(ev.rho_per_vertex)):
            entry = {"forces": ev.forces[j].tolist(), "dual": ev.duals[j].tolist()}
            if ev.torsions is not None:
                entry["torsions"] = ev.torsions[j].tolist()
            per.append(entry)
        incumbents.append({"contacts": [int(i) for i in ev.contacts], "per_vertex": per})
    duals = np.zeros((0, 0)) if engine is None else scaling.dual(engine.pool.Y)
    decided = [] if engine is None else [{"contacts": [int(i) for i in e["contacts"]], "vertex": int(e["vertex"])}
                                         for e in engine.st.solver_decided]
    return {"format": FORMAT, "rexfs_version": __version__, "duals": duals.tolist(), "incumbents": incumbents,
            "solver_decided": decided}
