"""Continuous polishing of a discrete optimum: contacts slide on their faces to lower rho.

Contact i stays on the plane of its face, ``p_i = p_i0 + T_i s_i`` (``T_i`` an orthonormal basis
of the face, ``s_i`` inside the convex hull of that face's candidates, so it never leaves the
sampled region) with its face normal fixed. For every vertex ``w_j`` of W_R the forces must satisfy

    sum_i f_ij = -F_j,   sum_i (p_i - p_o) x f_ij = -M_j,   f_ij in cone i,   |f_ij| <= phi,

bilinear in (s_i, f_ij) through the moment balance. Each step linearizes the product around the
current forces (``(T_i ds_i) x f_ij ~ (T_i ds_i) x f_ij^k``), keeps ``|ds_i|_inf <= delta`` (a trust
region), and solves the resulting SOCP over (ds, f, phi) with clarabel; the step is accepted only if
the *exact* rho at the new points (Subproblem 1, every vertex) decreases, and the trust region grows
or shrinks accordingly (sequential convex programming). The returned rho is that exact value, never
worse than the discrete one.

``method = "bmi"`` (:mod:`rexfs.polish_bmi`) solves each round with the BMI engine instead
(Algorithm 1 on the bilinear balance over an active set of vertices): the same optimum on the paper
prism, about 30x slower (``scripts/polish_prism.py`` runs both).

Only planar faces move (all candidates sharing the contact's label have its normal); a contact on a
curved surface stays where it is.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import clarabel
import numpy as np
import scipy.sparse as sp
from scipy.spatial import ConvexHull, QhullError

from .candidates import Candidates
from .problem import GraspProblem
from .search.common import evaluate
from .solvers.clarabel_socp import default_settings


@dataclass
class PolishResult:
    status: str  # improved | unchanged
    rho_discrete: float
    rho: float
    contacts: tuple
    points: np.ndarray
    normals: np.ndarray
    moved: np.ndarray  # (m,) distance each contact moved
    steps: int = 0
    socp: int = 0
    history: list = field(default_factory=list)  # exact rho after each accepted step
    time: float = 0.0
    message: str = ""
    method: str = "sequential convex programming (trust region), exact SOCP re-evaluation"

    def to_dict(self) -> dict:
        return {"status": self.status, "rho_discrete": float(self.rho_discrete), "rho": float(self.rho),
                "contacts": [int(c) for c in self.contacts], "contact_points": self.points.tolist(),
                "contact_normals": self.normals.tolist(), "moved": self.moved.tolist(), "steps": int(self.steps),
                "socp": int(self.socp), "history": [float(h) for h in self.history], "time": float(self.time),
                "method": self.method,
                "message": self.message}


def face_patch(cands: Candidates, i: int):
    """(origin p0, tangent basis T (3, 2), half-planes A s <= b) of candidate i's planar face, or None."""
    same = np.flatnonzero(cands.labels == cands.labels[i]) if cands.labels[i] >= 0 else np.array([i])
    n = cands.normals[i]
    if len(same) < 3 or np.abs(cands.normals[same] - n).max() > 1e-9:
        return None
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1)
    T = np.column_stack([t1, np.cross(n, t1)])
    p0 = cands.points[i]
    try:
        hull = ConvexHull((cands.points[same] - p0) @ T)
    except QhullError:
        return None
    return p0, T, hull.equations[:, :2], -hull.equations[:, 2]


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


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
            E[6 * j + 3: 6 * j + 6, cf: cf + 3] = _skew(pts[i] - o)
            if patches[i] is not None:  # (T ds) x f^k = -[f^k x] T ds
                E[6 * j + 3: 6 * j + 6, col_s(i): col_s(i) + 2] = -_skew(forces[j, i] / scale) @ patches[i][1]
    blocks.append(E.tocsc())
    rhs.append(-V.reshape(-1))
    cones.append(clarabel.ZeroConeT(6 * l))
    # trust region and face polygons (nonnegative cone): b - A x >= 0 written as A x + s = b
    rows, b = [], []
    for i, patch in enumerate(patches):
        if patch is None:
            R = np.zeros((2, nv))
            R[0, col_s(i)] = R[1, col_s(i) + 1] = 1.0
            blocks.append(sp.csc_matrix(R))
            rhs.append(np.zeros(2))
            cones.append(clarabel.ZeroConeT(2))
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
        cones.append(clarabel.NonnegativeConeT(sum(len(x) for x in b)))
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
            cones += [clarabel.SecondOrderConeT(4), clarabel.SecondOrderConeT(4)]
    A = sp.vstack(blocks).tocsc()
    q = np.zeros(nv)
    q[0] = 1.0
    sol = clarabel.DefaultSolver(sp.csc_matrix((nv, nv)), q, A, np.concatenate(rhs), cones, default_settings()).solve()
    if str(sol.status) != "Solved":
        return None
    x = np.asarray(sol.x)
    return x[0] * scale, x[1: 1 + 2 * m].reshape(m, 2)


def polish(problem: GraspProblem, contacts, *, max_steps: int = 30, delta: float | None = None,
           time_limit: float = 60.0, method: str = "scp") -> PolishResult:
    """Polish a discrete 3D point-contact grasp (see the module docstring); ``method = "bmi"`` runs
    :func:`rexfs.polish_bmi.polish_bmi` (the BMI engine, ``max_steps`` rounds) instead."""
    if method == "bmi":
        from .polish_bmi import polish_bmi  # noqa: PLC0415 (it imports this module)

        return polish_bmi(problem, contacts, rounds=max_steps, delta=delta, time_limit=time_limit)
    if method != "scp":
        raise ValueError(f"method must be scp or bmi, got {method!r}")

    def propose(pts, s, patches, ev, delta, scale):
        out = _step(problem, ev.contacts, pts, s, patches, ev.forces, delta, scale)
        return None if out is None else out[1]

    return descend(problem, contacts, propose, max_steps=max_steps, delta=delta, time_limit=time_limit)


def descend(problem: GraspProblem, contacts, propose, *, max_steps: int, delta: float | None,
            time_limit: float) -> PolishResult:
    """The trust-region loop both polishers share. ``propose(pts, s, patches, ev, delta, scale)``
    returns face-coordinate steps ``ds`` (``(m, 2)``, ``|ds|_inf <= delta``) or ``None`` (no proposal:
    the region halves). A step is accepted only if the exact Subproblem 1 at the moved points (every
    vertex) is lower; the region then grows by 1.5, else halves. ``ev`` is the current exact
    evaluation (forces, per-vertex rho)."""
    t0 = time.perf_counter()
    if problem.dim != 3 or problem.contact.kind != "point":
        raise ValueError("polishing is implemented for 3D point contacts with Coulomb friction")
    c = problem.candidates
    idx = tuple(sorted(int(k) for k in contacts))
    sel = list(idx)
    patches = [face_patch(c, k) for k in idx]
    ev = evaluate(problem, idx, total=False)
    rho0 = rho = float(ev.rho)
    scale = float(np.abs(problem.wrench_set.vertices).max())
    extent = float(np.ptp(c.points, axis=0).max())
    delta = 0.05 * extent if delta is None else delta
    s = [np.zeros(2) for _ in idx]
    pts = c.points[sel].copy()
    socp, history, steps = len(problem.wrench_set.vertices), [], 0
    while steps < max_steps and delta > 1e-6 * extent and time.perf_counter() - t0 < time_limit:
        steps += 1
        ds = propose(pts, s, patches, ev, delta, scale)
        if ds is None:
            delta /= 2
            continue
        new_s = [s[i] + ds[i] if patches[i] is not None else s[i] for i in range(len(idx))]
        new_pts = np.array([patches[i][0] + patches[i][1] @ new_s[i] if patches[i] is not None else pts[i]
                            for i in range(len(idx))])
        moved = Candidates(new_pts, c.normals[sel], c.mu[sel], c.labels[sel])
        new = evaluate(GraspProblem(moved, problem.wrench_set, len(idx), problem.contact), range(len(idx)),
                       total=False)
        socp += len(problem.wrench_set.vertices)
        if new.rho is not None and new.rho < rho * (1 - 1e-9):
            s, pts, rho = new_s, new_pts, float(new.rho)
            ev = replace(new, contacts=idx)
            history.append(rho)
            delta *= 1.5
        else:
            delta /= 2
    improved = rho < rho0 * (1 - 1e-9)
    return PolishResult("improved" if improved else "unchanged", rho0, rho, idx, pts, c.normals[sel],
                        np.linalg.norm(pts - c.points[sel], axis=1), steps, socp, history,
                        time.perf_counter() - t0, "" if improved else "no step lowered the exact rho")
