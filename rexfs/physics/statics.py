"""What statics allows the simulated grasp: the friction and load factors beyond which it must slip.

The spheres of :mod:`.model` press with fixed normal forces ``fn_i`` (the plan's, times ``push``);
MuJoCo only chooses the tangential forces ``t_i`` (and a soft finger's torsion ``tau_i``) inside its
elliptic cones. The object is held at vertex ``w`` only if some choice balances it:

    sum_i [ -fn_i n_i + T_i t_i ; p_i x (-fn_i n_i + T_i t_i) + tau_i n_i ] + load * w = 0,
    || (t_i / mu_i, tau_i / mu_t) || <= s * fn_i                                   (eq. 3, MuJoCo's cone)

(``T_i`` a tangent basis at contact ``i``; a point contact has no ``tau``, a frictionless one no
``t``). :func:`friction_bound` is the smallest friction factor ``s`` with a solution,
:func:`load_bounds` the interval of ``load`` with one at a given ``s``: second-order cone programs
solved through the solver seam (:func:`rexfs.solvers.solve_conic`, Clarabel by default). Below
that friction, or outside that interval, no force MuJoCo can pick holds the object, so a simulation
that reports it held has missed a creeping slip: the independent reference the tests hold
:func:`rexfs.physics.check.check`'s survival factors to.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..spatial import tangent_frame


def _balance(plan, j: int, push: float):
    """``(A, b, cones)``: the balance ``A [t; tau] = b - load * w`` of vertex ``j`` (module docstring;
    ``b`` the normal forces' wrench, negated) and per contact the column indices of its cone's
    entries, each scaled by ``1 / mu`` (tangential) or ``1 / mu_t`` (torsion)."""
    P, N = plan.points, plan.normals
    fn = np.maximum(plan.normal_forces[j] * push, 0.0)  # a solver's -1e-9 is no force (a cone s fn < 0: none)
    cols, cones, b = [], [], np.zeros(6)
    for i, (p, n) in enumerate(zip(P, N)):
        b -= fn[i] * np.r_[-n, np.cross(p, -n)]
        entries = []
        if plan.condim > 1:
            for u in tangent_frame(n):
                entries.append((len(cols), 1.0 / plan.mu[i]))
                cols.append(np.r_[u, np.cross(p, u)])
        if plan.condim == 4:
            entries.append((len(cols), 1.0 / max(plan.torsional_mu, 1e-12)))
            cols.append(np.r_[np.zeros(3), n])
        cones.append(entries)
    A = np.column_stack(cols) if cols else np.zeros((6, 0))
    return A, b, cones, fn


def _socp(c, A_eq, b_eq, cones, fn, s_col: int | None, s_value: float | None, n: int):
    """``min c x`` with ``A_eq x = b_eq`` and each contact's cone ``||scaled entries|| <= s fn_i``
    (``s >= 0`` the variable ``s_col``, or the constant ``s_value``), through the solver seam
    (:func:`rexfs.solvers.solve_conic`): the optimal x, or None (infeasible)."""
    from ..solvers import solve_conic
    from ..solvers.conic import ConicProblem, Nonnegative, SecondOrder, Zero
    from ..solvers.status import INEXACT, OPTIMAL

    rows, b, dims = [sp.csc_matrix(A_eq)], [b_eq], [Zero(len(b_eq))]
    for entries, f in zip(cones, fn):
        if not entries:
            continue
        block = sp.lil_matrix((1 + len(entries), n))
        head = 0.0
        if s_col is None:
            head = s_value * f
        else:
            block[0, s_col] = -f
        for r, (col, scale) in enumerate(entries, start=1):
            block[r, col] = -scale
        rows.append(block.tocsc())
        b.append(np.r_[head, np.zeros(len(entries))])
        dims.append(SecondOrder(1 + len(entries)))
    if s_col is not None:  # s >= 0
        rows.append(sp.csc_matrix(([-1.0], ([0], [s_col])), shape=(1, n)))
        b.append(np.zeros(1))
        dims.append(Nonnegative(1))
    sol = solve_conic(ConicProblem(np.asarray(c, float), sp.vstack(rows).tocsc(), np.concatenate(b), tuple(dims)))
    return np.asarray(sol.x) if sol.status in (OPTIMAL, INEXACT) else None


def friction_bound(plan, j: int, *, load: float = 1.0, push: float = 1.0) -> float:
    """The smallest factor of the plan's friction at which the normal forces of vertex ``j`` (times
    ``push``) can hold ``load * w_j`` (module docstring); ``inf`` when no friction can (a
    frictionless contact model's, or forces that do not balance along the normals)."""
    A, b, cones, fn = _balance(plan, j, push)
    k = A.shape[1]
    rhs = b - load * plan.vertices[j]
    if k == 0:
        return 0.0 if np.linalg.norm(rhs) <= 1e-9 * max(1.0, np.abs(b).max()) else float("inf")
    c = np.r_[np.zeros(k), 1.0]
    x = _socp(c, np.c_[A, np.zeros(6)], rhs, cones, fn, k, None, k + 1)
    return float("inf") if x is None else max(float(x[k]), 0.0)


def load_bounds(plan, j: int, *, mu: float = 1.0, push: float = 1.0) -> tuple[float, float] | None:
    """``(lo, hi)``: the factors ``load`` of ``w_j`` that the normal forces of vertex ``j`` (times
    ``push``) can hold at friction ``mu`` times the plan's (module docstring): an interval, None when
    it is empty."""
    if not np.any(plan.vertices[j]):  # no wrench to scale: any load, if the forces balance at all
        return (-np.inf, np.inf) if friction_bound(plan, j, load=0.0, push=push) <= mu else None
    A, b, cones, fn = _balance(plan, j, push)
    k = A.shape[1]
    A_eq = np.c_[A, plan.vertices[j]]  # [t; tau; load]; the cones bound t and tau, so load is bounded
    out = []
    for sign in (1.0, -1.0):
        x = _socp(np.r_[np.zeros(k), sign], A_eq, b, cones, fn, None, mu, k + 1)
        if x is None:
            return None
        out.append(float(x[k]))
    return out[0], out[1]
