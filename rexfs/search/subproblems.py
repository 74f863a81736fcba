"""The REFS subproblems for one combination of contacts.

* :class:`Subproblem2` -- eq. (8): ``min phi  s.t. ||f_i|| <= phi, sum_i G_i f_i = -w_vj,
  f_i in F_i`` as a second-order cone program (exact cones, eq. 3), solved by clarabel from sparse
  matrices built directly. ``criterion="total"`` replaces ``max_i ||f_i||`` by
  ``sqrt(sum_i ||f_i||^2)`` (the tie-breaking criterion of section IV-A).
* :func:`subproblem1` -- eq. (7): the max of Subproblem 2 over the vertices of W_R (the proof under
  eq. 8), with its early exit: stop as soon as a vertex is infeasible or exceeds a given bound.
* :class:`RelaxedLP` -- eq. (10): circumscribed L-sided pyramid and box-approximated norm
  ``|e_k' f_i| <= phi`` (a lower bound of Subproblem 2); ``modified=True`` gives the Modified
  Relaxed Problem of section IV-C: inscribed pyramid and ``|e_k' f_i| <= phi / sqrt(d)``.

  The paper writes ``phi / sqrt(2)``; that box lies inside the ball ``|f| <= phi`` only for d = 2.
  In 3D a cube of half-width ``phi / sqrt(2)`` reaches ``|f| = phi sqrt(3/2)``, so we use
  ``phi / sqrt(d)`` (equal to the paper's in 2D): then every Modified Relaxed solution is feasible
  for Subproblem 2 and its value is an upper bound of the exact one, as section IV-C intends.

Dual convention: for Subproblem 2 at ``(N, w)`` we report ``y = -z_balance`` (the solver's dual
multiplier of the balance rows, negated). Weak duality then reads ``rho_{N,w} >= -w.y / sum_i sigma_i(y)``
with equality at the optimum, where ``sigma_i(y) = max{(G_i' y).f : f in F_i, |f| <= 1}``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..problem.grasp_map import GraspMap
from ..solvers import LPProblem, conic_template, solve_lp
from ..solvers.conic import NAMED_CONES, SecondOrder, Zero
from ..solvers.status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL
from ..status import ABOVE_BOUND




@dataclass
class VertexSolution:
    """Solution of one Subproblem 2 (or LP) at one vertex of W_R."""

    status: str
    value: float
    variables: np.ndarray | None = None  # (m, k) local contact variables
    dual: np.ndarray | None = None  # y (D,), see module docstring
    raw_status: str = ""


class Subproblem2:
    """Reusable SOCP for Subproblem 2 with m contacts of one :class:`GraspMap`.

    Variables ``x = (phi, c_1, ..., c_m)`` with ``c_i`` the local contact variables; each contact's
    cones are its model's ``norm_rows`` and ``cone_rows`` (:mod:`rexfs.problem.contacts`). Only the coefficients change from one combination to the next, so one
    clarabel solver is built per (structure, criterion) and updated in place.
    """

    def __init__(self, data: GraspMap, m: int, criterion: str = "max"):
        if criterion not in ("max", "total"):
            raise ValueError(criterion)
        self.data, self.m, self.criterion = data, m, criterion
        D, k, kf = data.D, data.k, data.kf
        entries = []  # (row, col, const, slot, src, a, b): src 'W' -> W[idx[slot], a, b]; 'mu' -> const*mu
        cones = [Zero(D)]
        col = lambda i, j: 1 + i * k + j  # noqa: E731
        for i in range(m):
            for j in range(k):
                for r in range(D):
                    entries.append((r, col(i, j), 0.0, i, "W", r, j))
        row = D
        if criterion == "total":
            entries.append((row, 0, -1.0, -1, "c", 0, 0))
            for i in range(m):
                for j in range(kf):
                    entries.append((row + 1 + i * kf + j, col(i, j), -1.0, -1, "c", 0, 0))
            cones.append(SecondOrder(1 + m * kf))
            row += 1 + m * kf
        model = data.model
        per_contact = ([model.norm_rows(data.dim)] if criterion == "max" else []) + [model.cone_rows(data.dim)]
        for i in range(m):
            for cr in per_contact:  # s = (const + mu per_mu) (phi, c_i) in the cone, i.e. A x = -s
                for (r, v), a in np.ndenumerate(cr.const):
                    if a:
                        entries.append((row + r, 0 if v == 0 else col(i, v - 1), -a, -1, "c", 0, 0))
                for r, v in zip(*np.nonzero(cr.per_mu)):
                    entries.append((row + r, 0 if v == 0 else col(i, v - 1), -cr.per_mu[r, v], i, "mu", 0, 0))
                cones.append(NAMED_CONES[cr.cone](len(cr.const)))
                row += len(cr.const)
        rows = np.array([e[0] for e in entries])
        cols = np.array([e[1] for e in entries])
        self._const = np.array([e[2] for e in entries])
        src = np.array([e[4] for e in entries])
        slot = np.array([e[3] for e in entries])
        w_sel = src == "W"
        self._w_pos = np.flatnonzero(w_sel)
        self._w_slot = slot[w_sel]
        self._w_a = np.array([e[5] for e in entries])[w_sel]
        self._w_b = np.array([e[6] for e in entries])[w_sel]
        mu_sel = src == "mu"
        self._mu_pos = np.flatnonzero(mu_sel)
        self._mu_slot = slot[mu_sel]
        self._mu_coef = self._const[mu_sel]
        q = np.zeros(1 + m * k)
        q[0] = 1.0
        self._b = np.zeros(row)
        self._template = conic_template(q, rows, cols, self._values(np.arange(m) % data.candidates.n),
                                       (row, 1 + m * k), self._b, cones)
        self._current = None

    def _values(self, idx) -> np.ndarray:
        vals = self._const.copy()
        vals[self._w_pos] = self.data.blocks[idx[self._w_slot], self._w_a, self._w_b]
        vals[self._mu_pos] = self._mu_coef * self.data.candidates.mu[idx[self._mu_slot]]
        return vals

    def solve(self, idx, w) -> VertexSolution:
        """Solve at combination ``idx`` (m candidate indices) and vertex ``w`` (D,)."""
        idx = np.asarray(idx)
        key = tuple(idx.tolist())
        A_values = None if key == self._current else self._values(idx)
        self._current = key
        w = np.asarray(w, float)
        # rho is linear in w: solve for w / |w|_inf so that the solver's absolute tolerances are
        # relative ones whatever the units (a YCB object's W_R in newtons is ~1e-5)
        scale = float(np.abs(w).max()) or 1.0
        self._b[: self.data.D] = -w / scale
        self._template.update(A=A_values, b=self._b)
        sol = self._template.solve()
        if sol.status == INFEASIBLE:  # keep the Farkas ray: -w.y > 0 = sigma_i(y) for i in idx
            return VertexSolution(sol.status, sol.value, None, -sol.z[: self.data.D], sol.raw_status)
        if sol.status != OPTIMAL:  # reduced accuracy included: the search needs exact answers
            return VertexSolution(NUMERICAL_FAILURE, np.nan, raw_status=sol.raw_status)
        c = sol.x[1:].reshape(self.m, self.data.k) * scale
        return VertexSolution(OPTIMAL, sol.value * scale, c, -sol.z[: self.data.D], sol.raw_status)

    def world_forces(self, idx, variables) -> np.ndarray:
        """(m, d) forces on the object in the object frame from local variables (m, k)."""
        F = self.data.force_map[np.asarray(idx)]
        return np.einsum("mdk,mk->md", F, variables[:, : self.data.kf])


@dataclass
class Subproblem1Result:
    """Subproblem 1 (eq. 7) for one combination: the max of Subproblem 2 over the vertices."""

    status: str  # optimal | infeasible | numerical_failure | above_bound (early exit above the bound)
    value: float
    per_vertex: np.ndarray  # (l,) values, nan where not solved, inf where infeasible
    worst: int = -1
    solves: int = 0


def subproblem1(sp2: Subproblem2, idx, vertices, *, order=None, bound=np.inf) -> Subproblem1Result:
    """Max over vertices of Subproblem 2 (the proof under eq. 8).

    Vertices are solved in ``order``; the loop stops early when one is infeasible (then Subproblem 1
    has no solution) or exceeds ``bound`` (the combination cannot beat the incumbent; status
    ``above_bound``). A vertex that fails numerically does not stop the loop -- another vertex may
    still prove the combination infeasible or above the bound -- but leaves the result
    ``numerical_failure`` otherwise."""
    l = len(vertices)
    per = np.full(l, np.nan)
    order = range(l) if order is None else order
    best, worst, solves, failed = -np.inf, -1, 0, -1
    for j in order:
        s = sp2.solve(idx, vertices[j])
        solves += 1
        per[j] = s.value
        if s.status == INFEASIBLE:
            return Subproblem1Result(INFEASIBLE, np.inf, per, j, solves)
        if s.status == NUMERICAL_FAILURE:
            failed = j
            continue
        if s.value > best:
            best, worst = s.value, j
        if best > bound:
            return Subproblem1Result(ABOVE_BOUND, best, per, worst, solves)
    if failed >= 0:
        return Subproblem1Result(NUMERICAL_FAILURE, np.nan, per, failed, solves)
    return Subproblem1Result(OPTIMAL, best, per, worst, solves)


class RelaxedLP:
    """The Relaxed Problem (eq. 10) or, with ``modified=True``, the Modified Relaxed Problem (IV-C).

    Variables ``(phi, u_1, ..., u_m)``, ``u_i >= 0`` the magnitudes along the polyhedral cone's unit
    edge vectors; the force is ``f_i = V_i u_i`` in the object frame and the norm is replaced by the
    box ``|e_k' f_i| <= phi`` (relaxed) or ``<= phi / sqrt(d)`` (modified; see module docstring).
    """

    def __init__(self, data: GraspMap, m: int, modified: bool = False):
        self.data, self.m, self.modified = data, m, modified
        self.Wg, self.Fg = data.generator_blocks("inscribed" if modified else "circumscribed")
        self.L = self.Wg.shape[2]
        self.box = 1 / np.sqrt(data.dim) if modified else 1.0
        d, L = data.dim, self.L
        nv = 1 + m * L
        self.c = np.zeros(nv)
        self.c[0] = 1.0
        self.bounds = [(0, None)] * nv
        self.b_ub = np.zeros(2 * d * m)
        self._A_ub = np.zeros((2 * d * m, nv))
        self._A_ub[:, 0] = -self.box
        self._A_eq = np.zeros((data.D, nv))

    def matrices(self, idx):
        d, L = self.data.dim, self.L
        A_ub, A_eq = self._A_ub.copy(), self._A_eq.copy()
        for i, c in enumerate(idx):
            cols = slice(1 + i * L, 1 + (i + 1) * L)
            A_eq[:, cols] = self.Wg[c]
            A_ub[2 * d * i: 2 * d * i + d, cols] = self.Fg[c]
            A_ub[2 * d * i + d: 2 * d * (i + 1), cols] = -self.Fg[c]
        return A_ub, A_eq

    def solve(self, idx, w, matrices=None) -> VertexSolution:
        A_ub, A_eq = matrices if matrices is not None else self.matrices(idx)
        w = np.asarray(w, float)
        scale = float(np.abs(w).max()) or 1.0  # as in Subproblem2.solve: tolerances become relative
        sol = solve_lp(LPProblem(self.c, A_ub, self.b_ub, A_eq, -w / scale, self.bounds))
        u = None if sol.x is None else sol.x[1:].reshape(self.m, self.L) * scale
        return VertexSolution(sol.status, sol.value * scale, u, None, sol.message)

    def world_forces(self, idx, u) -> np.ndarray:
        return np.einsum("mdl,ml->md", self.Fg[np.asarray(idx)], u)


def linearized_subproblem1(lp: RelaxedLP, idx, vertices, *, order=None, bound=np.inf) -> Subproblem1Result:
    """Linearized Subproblem 1 (section IV-C): the max over vertices of the Modified Relaxed Problem."""
    l = len(vertices)
    per = np.full(l, np.nan)
    mats = lp.matrices(idx)
    best, worst, solves = -np.inf, -1, 0
    for j in (range(l) if order is None else order):
        s = lp.solve(idx, vertices[j], mats)
        solves += 1
        per[j] = s.value
        if s.status in (INFEASIBLE, NUMERICAL_FAILURE):
            return Subproblem1Result(s.status, np.inf if s.status == INFEASIBLE else np.nan, per, j, solves)
        if s.value > best:
            best, worst = s.value, j
        if best > bound:
            return Subproblem1Result(ABOVE_BOUND, best, per, worst, solves)
    return Subproblem1Result(OPTIMAL, best, per, worst, solves)
