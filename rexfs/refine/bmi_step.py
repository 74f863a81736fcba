"""Polishing with the BMI engine: each round is one BMI solved by Algorithm 1 (sequential SDP).

Unknowns: the face coordinates ``s_i`` of the moving contacts (``p_i = p_i0 + T_i s_i``, as in
:mod:`rexfs.refine.polish`), the forces ``f_ij`` at the *active* vertices ``j`` of W_R (those whose rho is
within ``active`` of the worst, at most ``max_active``; an active set keeps the SDPs small) and ``phi``. Constraints:

    sum_i f_ij = -F_j,   sum_i (p_i0 + T_i s_i - o) x f_ij = -M_j     (bilinear in s_i, f_ij)
    f_ij in cone i,   |f_ij| <= phi,   s_i in its face polygon,   |s_i - s_i^k|_inf <= delta

with objective ``phi`` (weight ``weight`` beside the rank penalty). The lifting gives one PSD block
per contact, ``(s_i, f_i1, f_i2, ...)`` (products s_i x f_ij only). Algorithm 1 starts its rank
penalty at the current grasp (a feasible rank-one point) rather than at the trace heuristic, so
every round moves from where the contacts are. The round's last iterate gives the new positions
(converged or not: any ``s_i`` in its polygon is a valid position, and the forces and ``phi`` of
the BMI are not used); they are accepted only if the *exact* Subproblem 1 at the new positions
(every vertex, SOCPs) is lower; the trust region grows on success
and shrinks otherwise. Never worse than the discrete rho.
"""

from __future__ import annotations

import numpy as np

from ..bmi import Program, solve_bmi
from .trust_region import PolishResult, descend
from ..problem.grasp_problem import GraspProblem

__all__ = ["polish_bmi"]


def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]], dtype=object)


def _round(problem, idx, pts, s, patches, forces, active, delta, scale, weight, max_iter):
    c = problem.candidates
    V = problem.wrench_set.vertices / scale
    o = problem.wrench_set.origin
    prog = Program()
    phi = prog.new_vars(1, "phi")[0]
    svars, x0 = [], [float(np.max(np.linalg.norm(forces[active], axis=2))) / scale]
    for i, patch in enumerate(patches):
        if patch is None:
            svars.append(None)
            continue
        v = prog.new_vars(2, f"s{i}")
        svars.append(v)
        x0 += [0.0, 0.0]
        _, _, A, b = patch
        prog.add_ineq([float(bb - A[k] @ s[i]) - (float(A[k, 0]) * v[0] + float(A[k, 1]) * v[1])
                       for k, bb in enumerate(b)])  # inside the face polygon
        prog.add_ineq([delta - v[0], delta + v[0], delta - v[1], delta + v[1]])  # trust region (ds = v)
    fvars = {}
    for j in active:
        for i in range(len(idx)):
            f = prog.new_vars(3, f"f{j}_{i}")
            fvars[j, i] = f
            x0 += list(forces[j, i] / scale)
            n_in = -c.normals[idx[i]]
            fn = f @ n_in
            t = [f[k] - fn * float(n_in[k]) for k in range(3)]
            prog.add_soc([float(c.mu[idx[i]]) * fn, *t])  # friction cone
            prog.add_soc([phi, *f])                          # |f| <= phi
        prog.add_eq([sum(fvars[j, i][k] for i in range(len(idx))) + float(V[j, k]) for k in range(3)])
        moment = np.zeros(3, dtype=object)
        for i in range(len(idx)):
            r = pts[i] - o
            if svars[i] is not None:
                T = patches[i][1]
                r = np.array([float(r[k]) + float(T[k, 0]) * svars[i][0] + float(T[k, 1]) * svars[i][1]
                              for k in range(3)], dtype=object)
            moment = moment + _cross(r, fvars[j, i])
        prog.add_eq([moment[k] + float(V[j, 3 + k]) for k in range(3)])
    prog.minimize(phi)
    bmi = solve_bmi(prog, objective_weight=weight, max_iter=max_iter, randomize=False, tol=1e-6, feas_tol=1e-6,
                    x_start=np.array(x0), accept_inexact=True)
    if bmi.x is None:
        return None, bmi
    ds = [np.array([v[0].value(bmi.x), v[1].value(bmi.x)]) if v is not None else np.zeros(2) for v in svars]
    return np.array(ds), bmi


def polish_bmi(problem: GraspProblem, contacts, *, rounds: int = 30, delta: float | None = None,
               weight: float = 1.0, active: float = 0.05, max_active: int = 6, max_iter: int = 10,
               time_limit: float = 120.0) -> PolishResult:
    """Polish a discrete 3D point-contact grasp with the BMI engine (see the module docstring)."""
    sdp = 0

    def propose(pts, s, patches, ev, delta, scale):
        nonlocal sdp
        per = np.asarray(ev.rho_per_vertex, float)
        order = np.argsort(-per)[:max_active]  # the worst vertices, at most max_active of them
        act = [int(j) for j in order if per[j] >= (1 - active) * per.max()]
        ds, bmi = _round(problem, ev.contacts, pts, s, patches, ev.forces, act, delta, scale, weight, max_iter)
        sdp += bmi.sdp_calls
        return ds  # None on a solver failure: no proposal

    out = descend(problem, contacts, propose, max_steps=rounds, delta=delta, time_limit=time_limit)
    out.message = (out.message.replace("step", "round") + f" ({sdp} SDPs)").strip()
    out.method = "BMI engine (Algorithm 1 rounds on an active vertex set), exact SOCP re-evaluation"
    return out
