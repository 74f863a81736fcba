"""The trust-region loop both polishers share (:mod:`rexfs.refine.polish`, SCP steps; :mod:`rexfs.refine.bmi_step`,
BMI rounds), the face patches the contacts slide on, and :class:`PolishResult`.

Contact i stays on the plane of its face, ``p_i = p_i0 + T_i s_i`` (``T_i`` an orthonormal basis of the
face, ``s_i`` inside the convex hull of that face's candidates). A proposed step is accepted only if the
*exact* rho at the moved points (Subproblem 1, every vertex of W_R) is lower; never worse than the
discrete rho.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..problem.candidates import Candidates
from ..problem.grasp_problem import GraspProblem
from ..search.common import evaluate
from ..spatial import tangent_frame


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
    T = np.column_stack(tangent_frame(n))
    p0 = cands.points[i]
    try:
        hull = ConvexHull((cands.points[same] - p0) @ T)
    except QhullError:
        return None
    return p0, T, hull.equations[:, :2], -hull.equations[:, 2]


def descend(problem: GraspProblem, contacts, propose, *, max_steps: int, delta: float | None,
            time_limit: float) -> PolishResult:
    """The trust-region loop both polishers share. ``propose(pts, s, patches, ev, delta, scale)``
    returns face-coordinate steps ``ds`` (``(m, 2)``, ``|ds|_inf <= delta``) or ``None`` (no proposal:
    the region halves). A step is accepted only if the exact Subproblem 1 at the moved points (every
    vertex) is lower; the region then grows by 1.5, else halves. ``ev`` is the current exact
    evaluation (forces, per-vertex rho)."""
    t0 = time.perf_counter()
    if problem.dim != 3 or not problem.contact.polishable:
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
        moved = Candidates(new_pts, c.normals[sel], c.mu[sel], c.labels[sel], orientation="outward")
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
