"""Result objects. Each carries a status, the answer, the papers' counters and timings, and a
``to_dict()`` that is exactly what ``result.json`` holds (scipy's ``OptimizeResult`` in spirit).

Statuses: ``optimal`` (global optimum over the candidates, to ``tol``), ``infeasible`` (no
combination balances every vertex of W_R), ``numerical_failure`` (a solver failed on a
combination that could matter; the best grasp found so far is still reported).

Units: those of the problem (rexfs is unit-agnostic; SI by convention): rho and forces in N, points in
m, time in s. Forces are those the fingers apply to the object (REFS eq. 2, ``sum_i G_i f_i = -w``).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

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


def _rho_text(rho) -> str:
    return "None" if rho is None else f"{rho:.4g} N"


@dataclass
class GraspEvaluation:
    """Subproblem 1 (REFS eq. 7) at one given combination: ``rho`` (N, the largest contact force the
    worst vertex of W_R needs), ``rho_per_vertex`` (N, Subproblem 2 at each vertex, eq. 8), the
    ``worst_vertex`` (-1: none solved) and the contact ``forces`` (N, applied by the fingers to the
    object, in the object frame)."""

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

    def __repr__(self) -> str:
        return (f"GraspEvaluation(status={self.status!r}, rho={_rho_text(self.rho)}, "
                f"contacts={[int(c) for c in self.contacts]}, worst_vertex={self.worst_vertex})")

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
    certificate method its ``engine`` (what :func:`rexfs.search.certificate.build_certificate` reads),
    an anytime method its ``trace``: ``(s since the start, best value found (inf: none yet), proved
    lower bound)`` points, the last at the end (``result.json``'s ``trace``, see :func:`rexfs.search.solve`)."""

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
    trace: list = field(default_factory=list)


@dataclass(repr=False)
class SearchResult:
    """Outcome of a combinatorial search (REFS eq. 5), what :func:`rexfs.solve` returns.

    ``status`` (:mod:`rexfs.status`), ``rho`` (N: the least, over the combinations, of the largest
    contact force that balances every wrench of W_R; None: no grasp), ``contacts`` (candidate indices,
    ascending), ``evaluation`` (Subproblem 1 at them: forces per vertex), the papers' ``counters``,
    ``timings`` (s), ``ties``, ``unresolved`` and the method's ``extra`` keys (``top``,
    ``lower_bound``, ``gap``, ...). ``problem``: the problem solved (set by :func:`rexfs.solve`), from
    which :meth:`to_dict`, :meth:`plot` and :meth:`save` read the contacts' points, normals and mu."""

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
    certificate: dict | None = None  # method fast: see rexfs.search.certificate
    problem: object = field(default=None, compare=False)

    def __repr__(self) -> str:
        gap = self.extra.get("gap")
        more = "" if gap is None else f", gap={gap:.3g}"
        return (f"SearchResult(status={self.status!r}, rho={_rho_text(self.rho)}, "
                f"contacts={[int(c) for c in self.contacts]}, method={self.method!r}{more}, "
                f"{self.timings.get('total', 0.0):.3g} s)")

    def to_dict(self, candidates=None) -> dict:
        """The search's part of ``result.json``: JSON types only, the contacts' points, normals and mu
        read from ``candidates`` (default: those of :attr:`problem`)."""
        if candidates is None and self.problem is not None:
            candidates = self.problem.candidates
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

    def plot(self, path=None):
        """The grasp as ``rexfs run`` draws it (``grasp.png``: candidates, contacts, friction cones and
        the forces at the worst vertex of W_R), written to ``path`` when given; returns a matplotlib
        ``Figure`` showing that picture."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.image import imread

        from ..viz.plots import plot_grasp

        if self.problem is None or self.evaluation is None:
            raise ValueError("nothing to plot: the result has no grasp or no problem (use rexfs.solve's result)")
        p = self.problem
        outline, mesh = p.drawing()
        with tempfile.TemporaryDirectory() as tmp:
            png = plot_grasp(Path(path) if path is not None else Path(tmp) / "grasp.png", p.candidates,
                             list(self.contacts), outline=outline, mesh=mesh, forces=self.evaluation.worst_forces,
                             title=f"{p.name}: {p.fingers} fingers, {self.method}", rho=self.rho)
            image = imread(png)
        dpi = 100
        fig = Figure(figsize=(image.shape[1] / dpi, image.shape[0] / dpi), dpi=dpi)
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0, 0, 1, 1))
        ax.imshow(image)
        ax.set_axis_off()
        return fig

    def save(self, out_dir) -> Path:
        """Write :meth:`to_dict` as ``out_dir/result.json`` and, when there is a grasp, ``grasp.png``
        (a plot never loses the result, see :func:`rexfs.result.draw`); returns ``out_dir``."""
        from ..result import draw, write_result

        out_dir = Path(out_dir)
        if self.problem is not None and self.evaluation is not None:
            draw(out_dir / "grasp.png", self.plot)
        write_result(self, out_dir)
        return out_dir
