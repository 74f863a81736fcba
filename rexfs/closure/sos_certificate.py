"""The SOS certificate of a lower bound of the Q1 metric (sec. 3.3 of Dai-Majumdar-Tedrake, eq. 22-28):
its program for fixed wrenches, its linearized joint step and its BMI in the contacts. Used by
:mod:`rexfs.closure.q1_sos`, which maximizes the bound over contacts on a sphere (Algorithm 2).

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
* :func:`joint_step` -- ``L2`` and the contacts moved together by one SDP on the linearized BMI
  (trust region on rigid rotations of the contacts about the sphere's centre).
* :func:`build_contact_bmi` -- step 2 of Algorithm 2: the certificate with ``L2_ij`` fixed and the contacts
  on a sphere unknown, a :class:`rexfs.bmi.Program`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations_with_replacement

import numpy as np
import scipy.sparse as sp

from ..bmi import Program
from ..bmi.program import Expr
from ..errors import InputError
from ..solvers import solve_conic
from ..solvers.conic import ConicProblem, Nonnegative, PSDTriangle, Zero, psd_triangle_index, smat, svec, svec_dim
from ..solvers.status import OPTIMAL
from ..spatial import skew
from .quality import q1_weight

__all__ = ["SOSBound", "sos_q1_bound", "joint_step", "build_contact_bmi"]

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
