"""The resolved problem of a search run: ``config.toml`` + ``candidates.csv`` in its result folder.

Everything that defines the claim of a run is written out explicitly -- every candidate (point,
outward normal, mu, label) to full float precision, every W_R vertex with its moment origin, the
fingers, the contact model, the search's tolerance and ranking depth -- so that ``rexfs verify``
rebuilds the problem from the folder alone, with no access to the original config, mesh or CSV.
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
    p = cfg.problem
    W = p.wrench_set
    grasp = {"fingers": p.fingers, **p.contact.to_config()}
    doc = {"name": cfg.name, "job": "search",
           "candidates": {"file": CANDIDATES, "normals": "outward"},  # as the run used them
           "task": {"type": "vertices", "vertices": W.vertices.tolist(), "origin": W.origin.tolist()},
           "grasp": grasp,
           "search": {"method": cfg.method, "top": cfg.top, "tol": cfg.tol, "criterion": cfg.criterion,
                      "jobs": cfg.jobs, "progress": cfg.progress},
           "output": {"plot": cfg.plot}}
    if cfg.refine:
        doc["refine"] = {"enabled": True, **cfg.refine}
    return doc


def resolved_files(cfg) -> dict[str, str]:
    """{file name: text} of the resolved problem."""
    import tomli_w

    return {CONFIG: tomli_w.dumps(resolved_document(cfg)), CANDIDATES: candidates_csv(cfg.problem.candidates)}


def problem_digest(problem) -> str:
    """SHA-256 over everything that defines a search's claim: candidates (points, normals, mu), W_R
    (vertices, origin), fingers, contact model (kind, torsional mu)."""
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
