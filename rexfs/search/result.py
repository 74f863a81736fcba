"""Result objects. Each carries a status, the answer, the papers' counters and timings, and a
``to_dict()`` that is exactly what ``result.json`` holds (scipy's ``OptimizeResult`` in spirit).

Statuses: ``optimal`` (global optimum over the candidates, to ``tol``), ``infeasible`` (no
combination balances every vertex of W_R), ``numerical_failure`` (a solver failed on a
combination that could matter; the best grasp found so far is still reported).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _num(x):
    if x is None:
        return None
    x = float(x)
    if np.isnan(x):
        return None
    if np.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def _arr(a):
    return None if a is None else np.asarray(a, dtype=float).tolist()


@dataclass
class GraspEvaluation:
    """Subproblem 1 at one given combination: rho, rho per vertex and the contact forces."""

    status: str
    contacts: tuple
    rho: float | None
    rho_per_vertex: np.ndarray
    worst_vertex: int
    forces: np.ndarray | None  # (l, m, d) world forces on the object at every vertex (nan if unsolved)
    torsions: np.ndarray | None = None  # (l, m) soft finger only
    duals: np.ndarray | None = None  # (l, D) y per vertex (Subproblem 2 duals, see subproblems.py)
    total_force: float | None = None  # the section IV-A criterion at this combination
    socp: int = 0

    @property
    def worst_forces(self):
        return None if self.forces is None or self.worst_vertex < 0 else self.forces[self.worst_vertex]

    def to_dict(self, candidates=None) -> dict:
        out = {
            "status": self.status,
            "rho": _num(self.rho),
            "contacts": [int(c) for c in self.contacts],
            "rho_per_vertex": [_num(v) for v in self.rho_per_vertex],
            "worst_vertex": int(self.worst_vertex),
            "worst_forces": _arr(self.worst_forces),
            "total_force": _num(self.total_force),
        }
        if self.torsions is not None and self.worst_vertex >= 0:
            out["worst_torsions"] = _arr(self.torsions[self.worst_vertex])
        if candidates is not None:
            idx = list(self.contacts)
            out["contact_points"] = candidates.points[idx].tolist()
            out["contact_normals"] = candidates.normals[idx].tolist()
            out["contact_mu"] = candidates.mu[idx].tolist()
        return out


@dataclass
class MethodOutcome:
    """What a search method (:mod:`rexfs.search.methods`) hands back to :func:`rexfs.search.solve`, in the
    search's unit scaling (:mod:`rexfs.problem.scaling`); ``solve`` turns it into a :class:`SearchResult`.

    ``best``: the optimum's value (inf: no combination found feasible); ``ties``: the combinations
    within ``tol`` of it; ``unresolved``: those a solver failed on; ``counters``; ``search_time`` (s).
    Stopped early: ``stopped`` (timeout / interrupted), ``message`` and ``lower_bound`` (proved over
    all combinations). A ranking method adds ``ranked`` ((value, combination) best first), a
    certificate method its ``engine`` (what :func:`rexfs.search.certificate.build_certificate` reads)."""

    best: float
    ties: list
    unresolved: list
    counters: dict
    search_time: float = 0.0
    stopped: str | None = None
    message: str = ""
    lower_bound: float = 0.0
    ranked: list = field(default_factory=list)
    engine: object = field(default=None, repr=False)


@dataclass
class SearchResult:
    """Outcome of a combinatorial search (REFS eq. 5)."""

    status: str
    method: str
    rho: float | None
    contacts: tuple
    evaluation: GraspEvaluation | None
    counters: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    ties: list = field(default_factory=list)
    message: str = ""
    unresolved: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)
    certificate: dict | None = field(default=None, repr=False)  # method fast: see rexfs.search.certificate

    def to_dict(self, candidates=None) -> dict:
        out = {"status": self.status, "method": self.method, "rho": _num(self.rho),
               "contacts": [int(c) for c in self.contacts]}
        if self.evaluation is not None:
            ev = self.evaluation.to_dict(candidates)
            ev.pop("status")
            ev.pop("rho")
            ev.pop("contacts")
            out.update(ev)
        else:
            out.update({"contact_points": [], "contact_normals": [], "rho_per_vertex": [],
                        "worst_vertex": -1, "worst_forces": None, "total_force": None})
        out["ties"] = [[int(c) for c in t] for t in self.ties]
        out["counters"] = dict(self.counters)
        out["timings"] = {k: float(v) for k, v in self.timings.items()}
        out["message"] = self.message
        out["unresolved"] = [[int(c) for c in t] for t in self.unresolved]
        out.update(self.extra)
        return out
