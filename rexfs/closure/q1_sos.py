"""SOS lower bound of the Q1 metric and its maximization over contacts on a sphere (sec. 3.3 of
Dai-Majumdar-Tedrake, eq. 22-28, Algorithm 2).

Wrench set (eq. 22): ``W = conv{V_ij}``, ``V_ij = (e_ij, x_i x e_ij)`` with unit cone edges ``e_ij``
(outward normals; forces push into the object, as in :mod:`rexfs.closure.quality`). ``Q1 >= r`` iff (27)

    ``V_ij' a + b >= 0 for all i, j  and  a' Q_w^{-1} a = 1   =>   b >= r``,

whose S-procedure certificate (28a)-(28b) in the indeterminates ``y = (a, b)`` (7 of them) is

    ``b - r - L1(y) (a' Q_w^{-1} a - 1) - sum_ij L2_ij(y) (V_ij' a + b) = Phi2(y)' H Phi2(y)``, ``H >= 0``,
    ``L2_ij(y) = Phi1(y)' G_ij Phi1(y)``, ``G_ij >= 0``,

with SOS quadratic multipliers ``L2_ij`` (Gram basis ``Phi1``), ``L1`` of degree 2 and ``Phi2`` the
monomials of degree <= 2 (the identity has degree 4). Elimination of ``b`` (exact, not a
relaxation): with these degrees the coefficients of ``b^4, b^3, b^2 a a`` force every ``b``-row of
``H`` and ``G_ij`` to vanish, so the certificate is equivalent to one in ``a`` alone,

    ``-r - L1(a) (a' Q_w^{-1} a - 1) - sum_ij L2_ij(a) V_ij' a = Phi2(a)' H Phi2(a)``, ``H >= 0`` (28 x 28),
    ``sum_ij L2_ij(a) = 1 + lam (1 - a' Q_w^{-1} a)``, ``L2_ij = Phi1(a)' G_ij Phi1(a)``, ``G_ij >= 0`` (7 x 7),

``Phi1 = (1, a)``: direction-dependent convex weights of the wrenches. Keeping ``b`` gives the same
optimum but no strict interior (clarabel then fails). The identity is
imposed coefficient by coefficient (210 + 28 equations). Constant multipliers cannot certify any
``r > 0`` (a single linear function of ``a`` is not ``>= r`` on the whole ellipsoid).

* :func:`sos_q1_bound` -- fixed ``V`` (fixed contacts and linearized cones): one SDP (step 1 of
  Algorithm 2), built directly as a sparse conic program. Any ``r`` it returns is a lower bound of the
  exact Q1 up to the solver's tolerance; :func:`rexfs.closure.quality.hull_q1` (qhull H-representation,
  Appendix) is the reference.
* :func:`optimize_sphere_grasp` -- Algorithm 2 on a sphere: alternate step 1 with step 2, a BMI in the
  contacts solved with :func:`rexfs.bmi.solve_bmi` (sequential SDP): ``L2_ij`` fixed, unknowns are the
  contact points ``x_i``, the tangent frames ``(u_i, v_i)`` that orient the linearized cones (edges
  ``e_ij = (-x_i / R + mu (cos t_j u_i + sin t_j v_i)) / sqrt(1 + mu^2)``, linear in them; the torques
  ``x_i x e_ij`` are bilinear), ``L1``, ``H`` and ``r`` (maximized). The sphere/frame constraints
  ``|x_i| = R``, ``|u_i| = |v_i| = 1``, ``u_i'v_i = u_i'x_i = v_i'x_i = 0`` are bilinear equalities. The
  BMI's point is then snapped exactly onto the sphere/orthonormal frames and re-certified by step 1,
  so every reported bound is an SOS certificate of the grasp actually reported.

* :func:`joint_step` -- ``L2`` and the contacts moved together by one SDP on the linearized BMI
  (trust region on rigid rotations of the contacts); our substitute for Algorithm 3, which searches
  them jointly by bisection on ``r`` over full BMIs (products of 28 Gram entries with bilinear wrenches:
  134 x 134 PSD blocks per contact after lifting). Alternation stalls short of the even grasp; the joint
  steps reach it (``scripts/q1_sphere.py`` runs both).

Not implemented: Algorithm 3's bisection itself, the force-closure constraints of sec. 3.1 inside step 2 (not needed: ``r > 0`` implies closure), other
shapes than the sphere, and quaternion-rotated cones (eq. 12-14; the free tangent frame plays that role).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import lru_cache
from itertools import combinations_with_replacement

import numpy as np
import scipy.sparse as sp

from ..bmi import Program, solve_bmi
from ..bmi.program import Expr
from ..errors import InputError
from ..solvers import solve_conic
from ..solvers.conic import ConicProblem, Nonnegative, PSDTriangle, Zero, psd_triangle_index, smat, svec, svec_dim
from ..solvers.status import OPTIMAL
from ..spatial import rotvec_matrix, skew, tangent_frame
from ..status import FEASIBLE, TIMEOUT
from .quality import edge_wrenches, hull_q1, q1_weight

__all__ = ["SOSBound", "sos_q1_bound", "joint_step", "cone_edges_from_frames", "sphere_wrenches",
           "SphereGraspIteration", "SphereGraspOptions", "SphereGraspResult", "optimize_sphere_grasp",
           "grasp_plane_angles", "build_contact_bmi"]

NY = 6  # indeterminates a_0..a_5 (b is eliminated exactly, see the module docstring)


# ------------------------------------------------------------------------------- polynomial bookkeeping
def _monos(deg):
    out = []
    for d in range(deg + 1):
        for combo in combinations_with_replacement(range(NY), d):
            e = [0] * NY
            for k in combo:
                e[k] += 1
            out.append(tuple(e))
    return out


def _add(m1, m2):
    return tuple(p + q for p, q in zip(m1, m2))


def _unit(k):
    e = [0] * NY
    e[k] = 1
    return tuple(e)


_ONE = (0,) * NY


@dataclass(frozen=True)
class _Tables:
    phi1: list      # (1, a): basis of the multipliers L2_j (7)
    phi2: list      # monomials of degree <= 2 in a: basis of H and of L1 (28)
    row: dict       # monomial of degree <= 4 -> equation row (210)
    row2: dict      # monomial of degree <= 2 -> row of the partition-of-unity identity (28)
    h_rows: np.ndarray
    h_vals: np.ndarray
    g_mult: np.ndarray
    g_rows: np.ndarray   # (28, 6): row of Phi1_k Phi1_l a_t for svec entry (k, l)
    g_rows2: np.ndarray  # (28,): row2 of Phi1_k Phi1_l


@lru_cache(maxsize=None)
def _tables() -> _Tables:
    phi1, phi2 = _monos(1), _monos(2)
    row = {m: k for k, m in enumerate(_monos(4))}
    row2 = {m: k for k, m in enumerate(phi2)}
    r2, c2, _ = psd_triangle_index(len(phi2))
    h_rows = np.array([row[_add(phi2[a], phi2[b])] for a, b in zip(r2, c2)])
    h_vals = np.where(r2 == c2, 1.0, np.sqrt(2.0))  # H_kl + H_lk = sqrt(2) * svec entry
    r1, c1, _ = psd_triangle_index(len(phi1))
    g_mult = np.where(r1 == c1, 1.0, np.sqrt(2.0))
    g_rows = np.array([[row[_add(_add(phi1[a], phi1[b]), _unit(t))] for t in range(6)]
                       for a, b in zip(r1, c1)])
    g_rows2 = np.array([row2[_add(phi1[a], phi1[b])] for a, b in zip(r1, c1)])
    return _Tables(phi1, phi2, row, row2, h_rows, h_vals, g_mult, g_rows, g_rows2)


def _quad_rows(mono, Qinv, row):
    """``(rows, vals)`` of ``y^mono * (a' Qinv a - 1)``."""
    rows, vals = [row[mono]], [-1.0]
    for s in range(6):
        for t in range(6):
            if Qinv[s, t] != 0:
                rows.append(row[_add(mono, _add(_unit(s), _unit(t)))])
                vals.append(Qinv[s, t])
    return rows, vals


def _fixed_rows(Qinv):
    """The V-independent part of the equations, over ``z = (r, lam, l[28], h[406])``.

    Block 1 (210 rows, monomials of degree <= 4): ``-r - L1 (a'Qinv a - 1) - [L2 terms] - Phi2'H Phi2 = 0``.
    Block 2 (28 rows): ``sum_j L2_j + lam (a'Qinv a - 1) = 1``. Returns COO triplets and sizes.
    """
    T = _tables()
    n_mono = len(T.row)
    rows, cols, vals = [T.row[_ONE]], [0], [-1.0]
    for k, mono in enumerate(T.phi2):  # -L1 (a'Qa - 1): column 2 + k
        rr, vv = _quad_rows(mono, Qinv, T.row)
        rows += rr
        cols += [2 + k] * len(rr)
        vals += [-v for v in vv]
    i_h = 2 + len(T.phi2)
    rows += list(T.h_rows)
    cols += list(range(i_h, i_h + len(T.h_rows)))
    vals += list(-T.h_vals)
    rr, vv = _quad_rows(_ONE, Qinv, T.row2)  # lam (a'Qa - 1) in block 2
    rows += [n_mono + x for x in rr]
    cols += [1] * len(rr)
    vals += vv
    return rows, cols, vals, i_h + len(T.h_rows)


# ------------------------------------------------------------------------------------ step 1: fixed V
@dataclass
class SOSBound:
    """``r`` the certified lower bound (``nan`` when the SDP failed); ``G`` the 7x7 Gram matrices of
    the multipliers ``L2_j`` (one per wrench row of ``V``); ``status`` the solver status;
    ``residual`` the largest violation of the coefficient equations at the solution."""

    r: float
    status: str
    G: np.ndarray | None
    time: float
    residual: float = float("nan")


def sos_q1_bound(V, Q_w=None, *, settings: dict | None = None) -> SOSBound:
    """Largest ``r`` with a (28a)-(28b) certificate for the wrenches ``V`` (``(n, 6)``), one SDP."""
    start = time.perf_counter()
    V = np.asarray(V, float)
    if V.ndim != 2 or V.shape[1] != 6 or len(V) == 0 or not np.all(np.isfinite(V)):
        raise InputError(f"V must be a finite (n, 6) array, got shape {V.shape}")
    Aeq, beq, i_g = _certificate_rows(V, np.linalg.inv(q1_weight(Q_w)))
    sol = solve_conic(_certificate_sdp(Aeq, beq, len(V)), settings=settings)
    if sol.status != OPTIMAL:
        return SOSBound(float("nan"), sol.exact_status, None, time.perf_counter() - start)
    z = sol.x
    G = _grams(z, i_g, len(V))
    res = float(np.abs(Aeq @ z - beq).max())
    return SOSBound(float(z[0]), sol.status, G, time.perf_counter() - start, res)


def _certificate_rows(V, Qinv):
    """Equality rows ``Aeq z = beq`` of (28a)-(28b) over ``z = (r, lam, l, svec H, svec G_1, ...)``."""
    T = _tables()
    n_mono, n_eq2 = len(T.row), len(T.row2)
    n1 = svec_dim(len(T.phi1))
    nV = len(V)
    rows, cols, vals, i_g = _fixed_rows(Qinv)
    rows, cols, vals = [np.asarray(rows)], [np.asarray(cols)], [np.asarray(vals, float)]
    for j in range(nV):  # -L2_j (V_j' a) in block 1, +L2_j in block 2
        gcols = np.arange(n1) + i_g + j * n1
        rows.append(T.g_rows.ravel())
        cols.append(np.repeat(gcols, 6))
        vals.append(-(T.g_mult[:, None] * V[j][None, :]).ravel())
        rows.append(n_mono + T.g_rows2)
        cols.append(gcols)
        vals.append(T.g_mult)
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    m_eq = n_mono + n_eq2
    Aeq = sp.csc_matrix((vals, (rows, cols)), shape=(m_eq, i_g + nV * n1))
    beq = np.zeros(m_eq)
    beq[n_mono + T.row2[_ONE]] = 1.0
    return Aeq, beq, i_g


def _certificate_sdp(Aeq, beq, nV):
    """The conic program maximizing ``r = z[0]``: the equalities, then ``H >= 0`` and
    ``G_j >= 0`` on the trailing svec entries of ``z``."""
    T = _tables()
    n_psd = svec_dim(len(T.phi2)) + nV * svec_dim(len(T.phi1))  # s = (svec H, svec G_1, ...)
    nz = Aeq.shape[1]
    psd = sp.hstack([sp.csc_matrix((n_psd, nz - n_psd)), -sp.identity(n_psd)])
    A = sp.vstack([Aeq, psd]).tocsc()
    b = np.concatenate([beq, np.zeros(n_psd)])
    cones = [Zero(Aeq.shape[0]), PSDTriangle(len(T.phi2))] + [PSDTriangle(len(T.phi1))] * nV
    q = np.zeros(nz)
    q[0] = -1.0
    return ConicProblem(q, A, b, cones)


def _grams(z, i_g, nV):
    n1 = svec_dim(len(_tables().phi1))
    return np.array([smat(z[i_g + j * n1: i_g + (j + 1) * n1]) for j in range(nV)])


def joint_step(V, G0, n_contacts: int, step: float, Q_w=None, *, settings: dict | None = None):
    """One linearized joint step in the multipliers and the contacts (our substitute for Algorithm 3).

    Each contact ``i`` turns rigidly with its cone by a small rotation ``omega_i`` about the sphere's
    centre; rotations preserve cross products, so ``V_ij(omega) = (R_i e_ij, R_i (x_i x e_ij))`` and to
    first order ``dV_ij = (omega_i x e_ij, omega_i x tau_ij)``. The bilinear term ``L2_ij V_ij`` of
    (28a) is linearized around the current ``(G0, V)`` as ``L2_ij V_ij + L2^0_ij dV_ij`` with *all*
    multipliers ``L1, L2, H`` free (alternation keeps ``L2`` fixed, which stalls where the best
    multipliers change with the contacts), ``|omega_i|_inf <= step``, ``r`` maximized: one SDP.
    Returns ``(omega (m, 3), predicted r, status)``; the caller re-certifies the rotated grasp exactly
    with :func:`sos_q1_bound`, so the linearization never enters a reported bound.
    """
    T = _tables()
    Qinv = np.linalg.inv(q1_weight(Q_w))
    V = np.asarray(V, float)
    nV = len(V)
    per = nV // n_contacts
    Aeq, beq, _ = _certificate_rows(V, Qinv)
    nz = Aeq.shape[1]
    n1 = svec_dim(len(T.phi1))
    rows, cols, vals = [], [], []
    for j in range(nV):
        i = j // per
        e, tau = V[j, :3], V[j, 3:]
        # dV_j = M_j omega_i with omega x v = -[v]x omega
        M = np.vstack([-skew(e), -skew(tau)])  # (6, 3)
        g0 = T.g_mult * svec(G0[j])  # coefficients of Phi1_k Phi1_l in L2^0_j
        for kl in range(n1):
            if g0[kl] == 0:
                continue
            for t in range(6):
                for c in range(3):
                    if M[t, c] != 0:
                        rows.append(T.g_rows[kl, t])
                        cols.append(nz + 3 * i + c)
                        vals.append(-g0[kl] * M[t, c])
    dA = sp.csc_matrix((vals, (rows, cols)), shape=(Aeq.shape[0], nz + 3 * n_contacts))
    Aeq2 = (sp.hstack([Aeq, sp.csc_matrix((Aeq.shape[0], 3 * n_contacts))]) + dA).tocsc()
    n_w = 3 * n_contacts
    # cones: zero (equalities), nonneg (box on omega), then the PSD blocks on svec(H), svec(G_j)
    n_psd = svec_dim(len(T.phi2)) + nV * n1
    ntot = nz + n_w
    box = sp.hstack([sp.csc_matrix((n_w, nz)), sp.identity(n_w)])
    psd = sp.hstack([sp.csc_matrix((n_psd, nz - n_psd)), -sp.identity(n_psd), sp.csc_matrix((n_psd, n_w))])
    A = sp.vstack([Aeq2, box, -box, psd]).tocsc()
    b = np.concatenate([beq, np.full(2 * n_w, step), np.zeros(n_psd)])
    cones = [Zero(Aeq.shape[0]), Nonnegative(2 * n_w), PSDTriangle(len(T.phi2))] + [PSDTriangle(len(T.phi1))] * nV
    q = np.zeros(ntot)
    q[0] = -1.0
    sol = solve_conic(ConicProblem(q, A, b, cones), settings=settings)
    if sol.status != OPTIMAL:
        return None, float("nan"), sol.exact_status
    return sol.x[nz:].reshape(n_contacts, 3), float(sol.x[0]), sol.status


# -------------------------------------------------------------------------- cones and wrenches on a sphere
def cone_edges_from_frames(normals, U, W, mu: float, n_edges: int) -> np.ndarray:
    """``(m, n_edges, 3)`` unit edges ``(-c_i + mu (cos t_j u_i + sin t_j w_i)) / sqrt(1 + mu^2)``,
    ``t_j = 2 pi j / n_edges``, for outward normals ``c_i`` and tangent frames ``(u_i, w_i)``."""
    th = 2 * np.pi * np.arange(n_edges) / n_edges
    C, U, W = (np.asarray(a, float) for a in (normals, U, W))
    e = -C[:, None, :] + mu * (np.cos(th)[None, :, None] * U[:, None, :] + np.sin(th)[None, :, None] * W[:, None, :])
    return e / np.sqrt(1.0 + mu * mu)


def sphere_wrenches(points, U, W, mu: float, n_edges: int, radius: float = 1.0) -> np.ndarray:
    """``(m * n_edges, 6)`` rows ``V_ij = (e_ij, x_i x e_ij)`` of eq. (22) for contacts on a sphere."""
    P = np.asarray(points, float)
    return edge_wrenches(P, cone_edges_from_frames(P / radius, U, W, mu, n_edges))


def _snap(points, U, W, radius):
    """Nearest exact configuration: points on the sphere, ``(u, w)`` an orthonormal tangent frame."""
    P = np.asarray(points, float)
    C = P / np.linalg.norm(P, axis=1, keepdims=True)
    Us, Ws = [], []
    for c, u, w in zip(C, np.asarray(U, float), np.asarray(W, float)):
        u = u - (u @ c) * c
        if np.linalg.norm(u) < 1e-6:
            u, _ = tangent_frame(c)
        u /= np.linalg.norm(u)
        w2 = np.cross(c, u)
        Us.append(u)
        Ws.append(w2 if w2 @ w >= 0 else -w2)
    return radius * C, np.array(Us), np.array(Ws)


def grasp_plane_angles(points) -> np.ndarray:
    """Pairwise angles (deg) between the contact directions projected on their best-fit plane through
    the centre (normal: the least singular vector of the points)."""
    P = np.asarray(points, float)
    n = np.linalg.svd(P)[2][-1]
    Pp = P - np.outer(P @ n, n)
    Pp /= np.linalg.norm(Pp, axis=1, keepdims=True)
    m = len(P)
    return np.array([np.degrees(np.arccos(np.clip(Pp[i] @ Pp[j], -1, 1)))
                     for i in range(m) for j in range(i + 1, m)])


# ------------------------------------------------------------------------------ step 2: the BMI in V
def _accumulate(lin, quad, expr: Expr, c: float):
    for i, v in expr.lin.items():
        lin[i] = lin.get(i, 0.0) + c * v
    for k, v in expr.quad.items():
        quad[k] = quad.get(k, 0.0) + c * v


def build_contact_bmi(G, Q_w, m: int, mu: float, n_edges: int, radius: float = 1.0):
    """Step 2 of Algorithm 2 as a :class:`~rexfs.bmi.Program`: the multipliers ``L2_ij`` (Gram
    matrices ``G``, ``(m * n_edges, 7, 7)``) fixed; unknowns ``r`` (maximized), ``lam``, ``L1``, ``H``
    (an LMI) and per contact ``(x_i, u_i, w_i)``. Returns ``(program, r, contact_vars)`` where
    ``contact_vars[i]`` is the (3, 3) object array ``[x_i, u_i, w_i]``."""
    T = _tables()
    Qinv = np.linalg.inv(q1_weight(Q_w))
    n_mono, n_eq2 = len(T.row), len(T.row2)
    rows, cols, vals, i_g = _fixed_rows(Qinv)
    prog = Program()
    z = prog.new_vars(i_g, "z")  # r, lam, l[28], svec(H)[406], in _fixed_rows' column order
    lins = [dict() for _ in range(n_mono + n_eq2)]
    quads = [dict() for _ in range(n_mono + n_eq2)]
    consts = np.zeros(n_mono + n_eq2)
    consts[n_mono + T.row2[_ONE]] = -1.0
    for rr, cc, vv in zip(rows, cols, vals):
        lins[rr][cc] = lins[rr].get(cc, 0.0) + vv
    # contacts
    k = 1.0 / np.sqrt(1.0 + mu * mu)
    th = 2 * np.pi * np.arange(n_edges) / n_edges
    contact_vars = []
    Vexpr = []
    for i in range(m):
        x, u, w = prog.new_vars(3, f"x{i}"), prog.new_vars(3, f"u{i}"), prog.new_vars(3, f"w{i}")
        contact_vars.append(np.array([x, u, w], dtype=object))
        prog.add_eq([x @ x - radius ** 2, u @ u - 1.0, w @ w - 1.0, u @ w, u @ x, w @ x])
        for t in th:
            e = (-x / radius + mu * (np.cos(t) * u + np.sin(t) * w)) * k
            tau = [x[1] * e[2] - x[2] * e[1], x[2] * e[0] - x[0] * e[2], x[0] * e[1] - x[1] * e[0]]
            Vexpr.append([*e, *tau])
    G = np.asarray(G, float)
    if G.shape != (m * n_edges, len(T.phi1), len(T.phi1)):
        raise InputError(f"G must have shape {(m * n_edges, len(T.phi1), len(T.phi1))}, got {G.shape}")
    r1, c1, _ = psd_triangle_index(len(T.phi1))
    for j, Vj in enumerate(Vexpr):
        gs = T.g_mult * G[j][r1, c1] * np.where(r1 == c1, 1.0, np.sqrt(2.0))  # coefficient of Phi1_k Phi1_l
        for kl in range(len(gs)):
            if gs[kl] == 0:
                continue
            for t in range(6):  # -L2_j V_jt a_t
                rr = T.g_rows[kl, t]
                _accumulate(lins[rr], quads[rr], Vj[t], -gs[kl])
            consts[n_mono + T.g_rows2[kl]] += gs[kl]  # +L2_j in the partition of unity
    prog.add_eq([Expr(consts[q], lins[q], quads[q]) for q in range(n_mono + n_eq2)])
    # H >= 0 from its svec entries
    n2 = len(T.phi2)
    r2, c2, s2 = psd_triangle_index(n2)
    Hm = np.empty((n2, n2), dtype=object)
    i_h = 2 + n2
    for idx, (a, b, s) in enumerate(zip(r2, c2, s2)):
        Hm[a, b] = Hm[b, a] = z[i_h + idx] / s
    prog.add_lmi(Hm)
    prog.minimize(-z[0])
    return prog, z[0], contact_vars


# ------------------------------------------------------------------------------- Algorithm 2 on a sphere
@dataclass
class SphereGraspIteration:
    """One accepted grasp: ``sos_bound`` (step-1 certificate of this exact grasp), ``exact_q1``; the
    ``move`` that produced it (``"start"``, ``"alternation"`` or ``"joint"``), ``bmi_status`` (the
    step-2 BMI's outcome, or the joint step's SDP status) and ``sdp_calls`` spent on the move."""

    iteration: int
    sos_bound: float
    exact_q1: float
    points: np.ndarray
    angles: np.ndarray
    move: str
    bmi_status: str | None
    sdp_calls: int
    time: float

    def to_dict(self) -> dict:
        return {"iteration": self.iteration, "sos_bound": self.sos_bound, "exact_q1": self.exact_q1,
                "points": self.points.tolist(), "angles_deg": self.angles.tolist(), "move": self.move,
                "bmi_status": self.bmi_status, "sdp_calls": self.sdp_calls, "time": self.time}


@dataclass
class SphereGraspResult:
    """``status``: feasible (the grasp reported is force closure, its SOS bound certified) or timeout
    (``time_limit`` passed; the grasp reported is the last certified one); ``history``: one
    :class:`SphereGraspIteration` per accepted move (the start first)."""

    status: str
    points: np.ndarray
    frames: tuple
    history: list
    sdp_calls: int
    time: float
    message: str
    rejected: int = 0
    extras: dict = field(default_factory=dict)

    @property
    def sos_bound(self) -> float:
        return self.history[-1].sos_bound

    @property
    def exact_q1(self) -> float:
        return self.history[-1].exact_q1


def _values(x, vars3):
    return np.array([[x[next(iter(e.lin))] for e in row] for row in vars3])


METHODS = ("joint", "alternation")


@dataclass(frozen=True)
class SphereGraspOptions:
    """How :func:`optimize_sphere_grasp` moves the contacts: ``method`` (``"joint"`` or
    ``"alternation"``, :data:`METHODS`); the loop ends after ``max_outer`` accepted moves or
    ``time_limit`` seconds (None: none). Alternation: ``bmi_iter`` sequential-SDP iterations per step 2,
    objective ``-objective_weight * r``, seeded ``seed`` + the try's number; it stops at a relative gain
    below ``rel_tol``. Joint: the first trust region ``step`` (radians); it stops below ``min_step``."""

    method: str = "joint"
    max_outer: int = 60
    bmi_iter: int = 8
    objective_weight: float = 10.0
    rel_tol: float = 1e-3
    step: float = 0.1
    min_step: float = 1e-4
    seed: int = 0
    time_limit: float | None = None


@dataclass(frozen=True)
class _Sphere:
    """The constant description: the sphere's ``radius``, the friction ``mu`` and ``n_edges`` cone edges,
    the Q1 weight ``Q_w``."""

    mu: float
    n_edges: int
    radius: float
    Q_w: object

    def grasp(self, P, U, W) -> _SphereGrasp:
        """The grasp of points ``P`` and tangent frames ``U``, ``W`` (rows), certified by step 1."""
        V = sphere_wrenches(P, U, W, self.mu, self.n_edges, self.radius)
        return _SphereGrasp(P, U, W, V, sos_q1_bound(V, self.Q_w))


@dataclass
class _SphereGrasp:
    """Contact points ``P`` and tangent frames ``U``, ``W`` (rows), their wrench vertices ``V`` and the
    step-1 certificate ``cert`` (:class:`SOSBound`) of exactly this grasp."""

    P: np.ndarray
    U: np.ndarray
    W: np.ndarray
    V: np.ndarray
    cert: SOSBound


@dataclass
class _Move:
    """A proposed move: the moved points and frames ``(P, U, W)`` (None: it failed, ``message`` says why),
    the SDP calls it spent, the solver's ``status`` and (joint step) the bound the linearization predicts."""

    moved: tuple | None
    calls: int
    status: str | None
    predicted: float = 0.0
    message: str = ""


def _start_grasp(points, frames, mu, n_edges, radius, Q_w) -> tuple[_Sphere, _SphereGrasp]:
    """The sphere and the certified start grasp: ``points`` projected onto the sphere, ``frames`` (default:
    a fixed frame per normal) made orthonormal; InputError for bad input or a start without a positive
    SOS bound."""
    P = np.asarray(points, float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2:
        raise InputError(f"points must be (m, 3) with m >= 2, got {P.shape}")
    if not (mu > 0 and np.isfinite(mu)) or n_edges < 3:
        raise InputError("need mu > 0 and n_edges >= 3")
    if frames is None:
        C = P / np.linalg.norm(P, axis=1, keepdims=True)
        U, W = map(np.array, zip(*(tangent_frame(c) for c in C)))
    else:
        U, W = (np.asarray(f, float) for f in frames)
    sphere = _Sphere(mu, n_edges, radius, Q_w)
    start = sphere.grasp(*_snap(P, U, W, radius))
    if not np.isfinite(start.cert.r) or start.cert.r <= 0:
        raise InputError(f"the start grasp has no positive SOS bound (r = {start.cert.r}, {start.cert.status})")
    return sphere, start


class _Alternation:
    """Algorithm 2's step 2: a BMI in the contacts with the multipliers ``L2`` of step 1 fixed; a move is
    kept when it raises the certified bound, and the loop stops at the first that does not or at a
    relative gain below ``rel_tol``."""

    def __init__(self, opts: SphereGraspOptions):
        self.opts = opts

    def propose(self, sphere: _Sphere, cur: _SphereGrasp, it: int, tries: int) -> _Move:
        o = self.opts
        prog, _, cvars = build_contact_bmi(cur.cert.G, sphere.Q_w, len(cur.P), sphere.mu, sphere.n_edges,
                                           sphere.radius)
        bmi = solve_bmi(prog, objective_weight=o.objective_weight, max_iter=o.bmi_iter, tol=1e-4, feas_tol=1e-4,
                        randomize=False, seed=o.seed + tries)
        if bmi.x is None:
            return _Move(None, bmi.sdp_calls + 1, bmi.status,
                         message=f"step 2 returned no point ({bmi.status}: {bmi.message})")
        moved = _snap(*(_values(bmi.x, [c[k] for c in cvars]) for k in range(3)), sphere.radius)
        return _Move(moved, bmi.sdp_calls + 1, bmi.status)

    def judge(self, old: float, new: float, move: _Move, it: int) -> tuple[bool, bool, str | None]:
        """(accepted, stop, message or None) for the bound ``new`` after ``old`` at move ``it + 1``."""
        if not (np.isfinite(new) and new > old):
            return False, True, f"step 2 did not improve the certified bound at move {it + 1} ({new:.6g} < {old:.6g})"
        gain = (new - old) / old
        if gain < self.opts.rel_tol:
            return True, True, f"converged: relative gain {gain:.2e} < {self.opts.rel_tol:g} at move {it + 1}"
        return True, False, None


class _JointSteps:
    """Multipliers and contacts moved together (:func:`joint_step`, one SDP on the linearized BMI) in a
    trust region of rigid rotations: it doubles on good agreement (ratio > 0.75), halves on poor (< 0.25),
    quarters on a rejected move; the loop stops when it is below ``min_step`` radians."""

    def __init__(self, opts: SphereGraspOptions):
        self.opts, self.step = opts, opts.step

    def propose(self, sphere: _Sphere, cur: _SphereGrasp, it: int, tries: int) -> _Move:
        omega, predicted, status = joint_step(cur.V, cur.cert.G, len(cur.P), self.step, sphere.Q_w)
        if omega is None:
            return _Move(None, 2, status, message=f"joint step SDP failed ({status}) at move {it + 1}")
        R = [rotvec_matrix(o) for o in omega]
        return _Move(tuple(np.einsum("kij,kj->ki", R, X) for X in (cur.P, cur.U, cur.W)), 2, status, predicted)

    def judge(self, old: float, new: float, move: _Move, it: int) -> tuple[bool, bool, str | None]:
        """(accepted, stop, message or None) for the bound ``new`` after ``old`` at move ``it + 1``; updates
        the trust region."""
        improved = bool(np.isfinite(new) and new > old)
        if not improved:
            self.step /= 4.0
        else:
            ratio = (new - old) / max(move.predicted - old, 1e-15)
            self.step = min(2.0 * self.step, 0.5) if ratio > 0.75 else (self.step / 2.0 if ratio < 0.25
                                                                        else self.step)
        stop = self.step < self.opts.min_step
        message = (f"converged: trust region {self.step:.1e} rad < {self.opts.min_step:g} after "
                   f"{it + int(improved)} moves") if stop else None
        return improved, stop, message


def optimize_sphere_grasp(points, mu: float = 0.5, n_edges: int = 4, *, radius: float = 1.0, Q_w=None,
                          frames=None, options: SphereGraspOptions | None = None, callback=None,
                          **settings) -> SphereGraspResult:
    """Maximize the SOS lower bound of Q1 over ``m`` contacts on a sphere of ``radius``.

    Start from ``points`` (projected onto the sphere) with tangent frames ``frames = (U, W)`` (default:
    a fixed frame per normal) -- they should be a force-closure grasp (positive SOS bound). ``options``
    (:class:`SphereGraspOptions`; its fields may also be given as keywords, ``method="alternation"``,
    ``time_limit=...``) say how the contacts move; ``callback`` sees every accepted grasp.

    ``method = "alternation"`` is Algorithm 2: step 1 (:func:`sos_q1_bound`) gives ``r`` and ``L2``;
    step 2 (:func:`build_contact_bmi` + :func:`rexfs.bmi.solve_bmi`, ``bmi_iter`` sequential-SDP
    iterations, objective ``-objective_weight * r``) moves the contacts with ``L2`` fixed; the BMI's
    point is snapped onto the sphere / orthonormal frames. It stops after a rejected move or a relative
    gain below ``rel_tol``. With ``L2`` fixed it stalls where the best multipliers change with the
    contacts (measured: 113/128/119 degrees for the 0/60/150 start, see ``scripts/q1_sphere.py``).

    ``method = "joint"`` (default) moves multipliers and contacts together, as Algorithm 3 does, but by
    trust-region steps on the linearized BMI (:func:`joint_step`, one SDP) instead of a bisection over
    full BMIs: each rotated grasp is re-certified exactly by step 1, accepted only if the bound rises;
    the region doubles on good agreement (ratio > 0.75), halves on poor, quarters on rejection; it
    stops when the region is below ``min_step`` radians.

    Both: every reported bound is an SOS certificate of the exact grasp reported, the history is
    monotone, and the loop also ends after ``max_outer`` accepted moves or ``time_limit`` seconds.
    """
    opts = replace(options or SphereGraspOptions(), **settings)
    if opts.method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {opts.method!r}")
    start = time.perf_counter()
    sphere, cur = _start_grasp(points, frames, mu, n_edges, radius, Q_w)
    strategy = _JointSteps(opts) if opts.method == "joint" else _Alternation(opts)
    return _improve(sphere, cur, strategy, opts, start, callback)


def _improve(sphere: _Sphere, cur: _SphereGrasp, strategy, opts: SphereGraspOptions, start: float,
             callback) -> SphereGraspResult:
    """The loop of :func:`optimize_sphere_grasp` from the certified grasp ``cur``: ``strategy`` proposes a
    move, step 1 certifies it, ``strategy`` judges it; accepted grasps are the history."""
    hist = [SphereGraspIteration(0, cur.cert.r, hull_q1(cur.V, sphere.Q_w).q1, cur.P, grasp_plane_angles(cur.P),
                                 "start", None, 0, time.perf_counter() - start)]
    if callback:
        callback(hist[-1])
    message, rejected, it, tries, status, calls = f"max_outer = {opts.max_outer} moves", 0, 0, 0, FEASIBLE, 1
    while it < opts.max_outer:
        if opts.time_limit is not None and time.perf_counter() - start > opts.time_limit:
            message, status = f"time limit {opts.time_limit} s", TIMEOUT
            break
        tries += 1
        move = strategy.propose(sphere, cur, it, tries)
        if move.moved is None:
            message = move.message
            break
        new = sphere.grasp(*move.moved)
        calls += move.calls
        accepted, stop, why = strategy.judge(cur.cert.r, new.cert.r, move, it)
        message = why or message
        if not accepted:
            rejected += 1
        else:
            it += 1
            cur = new
            hist.append(SphereGraspIteration(it, new.cert.r, hull_q1(new.V, sphere.Q_w).q1, new.P,
                                             grasp_plane_angles(new.P), opts.method, move.status, move.calls,
                                             time.perf_counter() - start))
            if callback:
                callback(hist[-1])
        if stop:
            break
    return SphereGraspResult(status, cur.P, (cur.U, cur.W), hist, calls, time.perf_counter() - start, message,
                             rejected)
