"""The resolved problem of a search run: ``config.toml`` + ``candidates.csv`` in its result folder.

Everything that defines the claim of a run is written out explicitly -- every candidate (point,
outward normal, mu, label) to full float precision, every W_R vertex with its moment origin, the
fingers, the contact model, the certified margins, the search's tolerance and ranking depth -- so
that ``rexfs verify`` rebuilds the problem from the folder alone, with no access to the original
config, mesh or CSV. The candidates, W_R and contact model are the *nominal* ones, and the margins
are recorded beside them (only those > 0: a run without margins reads as before), so the verifier
re-derives the robust problem searched with the same :func:`rexfs.problem.margins.robust`.
``rexfs run DIR/config.toml`` reruns the same problem. The problem digest (:func:`problem_digest`)
names it in ``result.json``.
"""

from __future__ import annotations

import csv
import hashlib
import io
from pathlib import Path

import numpy as np

CONFIG = "config.toml"
CANDIDATES = "candidates.csv"


def candidates_csv(c) -> str:
    """CSV text of :class:`rexfs.problem.candidates.Candidates` (``repr`` floats: exact round trip)."""
    cols = ["x", "y", "z"][: c.dim] + ["nx", "ny", "nz"][: c.dim] + ["mu", "label"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for p, nv, m, lab in zip(c.points, c.normals, c.mu, c.labels):
        w.writerow([repr(float(v)) for v in (*p, *nv, m)] + [str(int(lab))])
    return buf.getvalue()


def resolved_document(cfg) -> dict:
    """The explicit config of a :class:`rexfs.config.search.RunConfig` (module docstring)."""
    p, mg = cfg.nominal, cfg.margins
    W = p.wrench_set
    grasp = {"fingers": p.fingers, **p.contact.to_config(),
             **_nonzero(friction_margin=mg.friction, normal_tolerance_deg=mg.normal_tolerance_deg,
                        position_tolerance=mg.position_tolerance)}
    if mg.position_tolerance > 0:  # derived from the object and by searches: recorded, re-derived from them
        grasp |= {"position_normal_spread_deg": list(mg.normal_spread_deg), "position_force_bound": mg.force_bound}
    doc = {"name": cfg.name, "job": "search",
           "candidates": {"file": CANDIDATES, "normals": "outward"},  # as the run used them
           "task": {"type": "vertices", "vertices": W.vertices.tolist(), "origin": W.origin.tolist(),
                    **_nonzero(load_margin=mg.load)},
           "grasp": grasp,
           "search": {"method": cfg.method, "top": cfg.top, "tol": cfg.tol, "criterion": cfg.criterion,
                      "jobs": cfg.jobs, "progress": cfg.progress},
           "output": {"plot": cfg.plot}}
    if cfg.refine:
        doc["refine"] = {"enabled": True, **cfg.refine}
    if cfg.physics:
        doc["validate"] = {"physics": True}
    return doc


def _nonzero(**margins) -> dict:
    return {k: v for k, v in margins.items() if v != 0}


def resolved_files(cfg) -> dict[str, str]:
    """{file name: text} of the resolved problem."""
    import tomli_w

    return {CONFIG: tomli_w.dumps(resolved_document(cfg)), CANDIDATES: candidates_csv(cfg.nominal.candidates)}


def problem_digest(problem) -> str:
    """SHA-256 over everything that defines a search's claim: candidates (points, normals, mu), W_R
    (vertices, origin), fingers, contact model (kind, torsional mu) -- of the problem searched, the
    robust one under margins (the nominal one itself when they are 0)."""
    h = hashlib.sha256()
    c, W = problem.candidates, problem.wrench_set
    for a in (c.points, c.normals, c.mu, W.vertices, W.origin):
        h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    h.update(f"|{problem.fingers}|{problem.contact.kind}|{problem.contact.torsional_mu!r}".encode())
    return h.hexdigest()


def load_resolved(folder):
    """The :class:`rexfs.config.search.RunConfig` of a result folder's ``config.toml`` (InputError if absent
    or invalid)."""
    from ..config.search import load_config

    return load_config(Path(folder) / CONFIG)
