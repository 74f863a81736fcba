"""Internal units of a search: every search runs on a problem of unit length and unit wrench.

REFS eq. (5) is homogeneous: moving every position by ``p -> o + (p - o) / L`` and every wrench by
``(f, m) -> (f / F, m / (F L))`` divides rho by ``F`` and leaves the optimal combination alone
(frame and unit invariance). The searches therefore solve the problem in these units,

* ``L = max_i |p_i - p_o|``, the candidates' largest distance from W_R's moment origin, and
* ``F = max_j max(|f_j|_inf, |m_j|_inf / L)``, W_R's largest force or moment-per-length,

so that solver tolerances, dual thresholds and the pool's cut-offs mean the same thing whether the
object is a micro-part in metres or a ship in millimetres (positions and wrenches from 1e-9 to 1e9
give the same answer). Results are mapped back: rho, forces and Subproblem 2 values times ``F``,
torsions times ``F L``, duals ``y = (y_f, y_m / L)`` (the support bound is homogeneous in y).

``INFEASIBLE_RATIO``: a combination whose proved bound exceeds ``INFEASIBLE_RATIO * F`` needs forces a
million times the task's own scale; "infeasible" means no combination does better (a scale-free
cut-off, checked the same way by ``rexfs verify``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

INFEASIBLE_RATIO = 1e6


def unit_scales(points: np.ndarray, origin: np.ndarray, vertices: np.ndarray) -> tuple[float, float]:
    """(L, F) of the module docstring; 1 where the data give no scale (all points at the origin,
    W_R = {0})."""
    r = np.asarray(points, float) - np.asarray(origin, float)
    L = float(np.linalg.norm(r, axis=1).max()) if len(r) else 0.0
    L = L if L > 0 and np.isfinite(L) else 1.0
    V = np.asarray(vertices, float)
    d = r.shape[1]
    F = float(max(np.abs(V[:, :d]).max(), np.abs(V[:, d:]).max() / L)) if V.size else 0.0
    return L, (F if F > 0 and np.isfinite(F) else 1.0)


@dataclass(frozen=True)
class UnitScaling:
    """The map between a problem and its unit-scaled copy (module docstring)."""

    length: float
    force: float
    dim: int

    @classmethod
    def of(cls, problem) -> "UnitScaling":
        W = problem.wrench_set
        L, F = unit_scales(problem.candidates.points, W.origin, W.vertices)
        return cls(L, F, problem.dim)

    @property
    def wrench_factors(self) -> np.ndarray:
        """Per-component factors taking a physical wrench to internal units."""
        nf = self.dim
        nm = 1 if self.dim == 2 else 3
        return np.concatenate([np.full(nf, 1.0 / self.force), np.full(nm, 1.0 / (self.force * self.length))])

    def problem(self, problem):
        """The unit-scaled copy of ``problem`` (same candidate indices, same contact model)."""
        from .candidates import Candidates
        from .grasp_problem import GraspProblem
        from .wrench_set import WrenchSet

        c, W = problem.candidates, problem.wrench_set
        cands = Candidates((c.points - W.origin) / self.length, c.normals, c.mu, c.labels, c.source, orientation="outward")
        Wn = WrenchSet(W.vertices * self.wrench_factors, np.zeros(self.dim), W.description)
        return GraspProblem(cands, Wn, problem.fingers, problem.contact.scaled(self.length), problem.name)

    def dual(self, Y) -> np.ndarray:
        """Internal duals (rows) -> physical duals ``(y_f, y_m / L)``."""
        Y = np.array(Y, dtype=float)
        Y[..., self.dim:] /= self.length
        return Y

    def evaluation(self, ev):
        """An internal :class:`rexfs.search.result.GraspEvaluation` in physical units."""
        F, L = self.force, self.length

        def times(x, k):
            return None if x is None else x * k

        return replace(ev, rho=times(ev.rho, F), rho_per_vertex=ev.rho_per_vertex * F, forces=times(ev.forces, F),
                       torsions=times(ev.torsions, F * L),
                       duals=None if ev.duals is None else self.dual(ev.duals), total_force=times(ev.total_force, F))
