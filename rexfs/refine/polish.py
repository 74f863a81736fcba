"""Continuous polishing of a discrete optimum: contacts slide on their faces to lower rho.

Contact i stays on the plane of its face, ``p_i = p_i0 + T_i s_i`` (``T_i`` an orthonormal basis
of the face, ``s_i`` inside the convex hull of that face's candidates, so it never leaves the
sampled region) with its face normal fixed. For every vertex ``w_j`` of W_R the forces must satisfy

    sum_i f_ij = -F_j,   sum_i (p_i - p_o) x f_ij = -M_j,   f_ij in cone i,   |f_ij| <= phi,

bilinear in (s_i, f_ij) through the moment balance. Each step linearizes the product around the
current forces (``(T_i ds_i) x f_ij ~ (T_i ds_i) x f_ij^k``), keeps ``|ds_i|_inf <= delta`` (a trust
region), and solves the resulting SOCP over (ds, f, phi); the step is accepted only if
the *exact* rho at the new points (Subproblem 1, every vertex) decreases, and the trust region grows
or shrinks accordingly (sequential convex programming). The returned rho is that exact value, never
worse than the discrete one.

``method = "bmi"`` (:mod:`rexfs.refine.bmi_step`) solves each round with the BMI engine instead
(Algorithm 1 on the bilinear balance over an active set of vertices): the same optimum on the paper
prism, more slowly (``scripts/polish_prism.py`` runs both and times them).

Only planar faces move (all candidates sharing the contact's label have its normal); a contact on a
curved surface stays where it is.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..problem.grasp_problem import GraspProblem
from ..solvers import solve_conic
from ..solvers.conic import ConicProblem, Nonnegative, SecondOrder, Zero
from ..solvers.status import OPTIMAL
from ..spatial import skew
from .trust_region import PolishResult, descend


def _step(problem, idx, pts, s, patches, forces, delta, scale):
    """One linearized SOCP: returns (phi, ds (m, 2)) or None if it did not solve."""
    c = problem.candidates
    V = problem.wrench_set.vertices / scale
    o = problem.wrench_set.origin
    l, m = len(V), len(pts)
    nf = l * m * 3
    nv = 1 + 2 * m + nf
    col_s = lambda i: 1 + 2 * i  # noqa: E731
    col_f = lambda j, i: 1 + 2 * m + 3 * (j * m + i)  # noqa: E731
    blocks, rhs, cones = [], [], []
    # balance (zero cone): force and linearized moment per vertex
    E = sp.lil_matrix((6 * l, nv))
    for j in range(l):
        for i in range(m):
            cf = col_f(j, i)
            E[6 * j: 6 * j + 3, cf: cf + 3] = np.eye(3)
            E[6 * j + 3: 6 * j + 6, cf: cf + 3] = skew(pts[i] - o)
            if patches[i] is not None:  # (T ds) x f^k = -[f^k x] T ds
                E[6 * j + 3: 6 * j + 6, col_s(i): col_s(i) + 2] = -skew(forces[j, i] / scale) @ patches[i][1]
    blocks.append(E.tocsc())
    rhs.append(-V.reshape(-1))
    cones.append(Zero(6 * l))
    # trust region and face polygons (nonnegative cone): b - A x >= 0 written as A x + s = b
    rows, b = [], []
    for i, patch in enumerate(patches):
        if patch is None:
            R = np.zeros((2, nv))
            R[0, col_s(i)] = R[1, col_s(i) + 1] = 1.0
            blocks.append(sp.csc_matrix(R))
            rhs.append(np.zeros(2))
            cones.append(Zero(2))
            continue
        _, _, A, bb = patch
        R = np.zeros((4 + len(A), nv))
        R[0, col_s(i)], R[1, col_s(i)], R[2, col_s(i) + 1], R[3, col_s(i) + 1] = 1, -1, 1, -1
        R[4:, col_s(i): col_s(i) + 2] = A
        rows.append(R)
        b.append(np.concatenate([np.full(4, delta), bb - A @ s[i]]))
    if rows:
        blocks.append(sp.csc_matrix(np.vstack(rows)))
        rhs.append(np.concatenate(b))
        cones.append(Nonnegative(sum(len(x) for x in b)))
    # cones: |f| <= phi and friction, per (vertex, contact)
    for j in range(l):
        for i in range(m):
            cf = col_f(j, i)
            N = np.zeros((4, nv))
            N[0, 0] = -1.0
            N[1:, cf: cf + 3] = -np.eye(3)
            n_in = -c.normals[idx[i]]
            Fm = np.zeros((4, nv))
            Fm[0, cf: cf + 3] = -c.mu[idx[i]] * n_in
            Fm[1:, cf: cf + 3] = -(np.eye(3) - np.outer(n_in, n_in))
            blocks += [sp.csc_matrix(N), sp.csc_matrix(Fm)]
            rhs += [np.zeros(4), np.zeros(4)]
            cones += [SecondOrder(4), SecondOrder(4)]
    A = sp.vstack(blocks).tocsc()
    q = np.zeros(nv)
    q[0] = 1.0
    sol = solve_conic(ConicProblem(q, A, np.concatenate(rhs), cones))
    if sol.status != OPTIMAL:
        return None
    x = sol.x
    return x[0] * scale, x[1: 1 + 2 * m].reshape(m, 2)


def polish(problem: GraspProblem, contacts, *, max_steps: int = 30, delta: float | None = None,
           time_limit: float = 60.0, method: str = "scp") -> PolishResult:
    """Polish a discrete 3D point-contact grasp (see the module docstring); ``method = "bmi"`` runs
    :func:`rexfs.refine.bmi_step.polish_bmi` (the BMI engine, ``max_steps`` rounds) instead."""
    if method == "bmi":
        from .bmi_step import polish_bmi

        return polish_bmi(problem, contacts, rounds=max_steps, delta=delta, time_limit=time_limit)
    if method != "scp":
        raise ValueError(f"method must be scp or bmi, got {method!r}")

    def propose(pts, s, patches, ev, delta, scale):
        out = _step(problem, ev.contacts, pts, s, patches, ev.forces, delta, scale)
        return None if out is None else out[1]

    return descend(problem, contacts, propose, max_steps=max_steps, delta=delta, time_limit=time_limit)
