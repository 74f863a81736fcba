"""A posture that touches the contacts and clears the scene, near a given posture (the reachability
BMIs', :mod:`rexfs.robots.pipeline`): nonlinear least squares over every free joint of the arm and
the hand (scipy's ``least_squares``, trust-region reflective within the joint limits, analytic
Jacobians) of

    | p_i(q) + R_i(q) u_i - t_i | / TIP_SCALE        every fingertip on its contact (eq. 20)
    LEVER | R_i(q) n_i + c_i | / TIP_SCALE           a face's normal against the object's (eq. 21)
    max(0, gap_k + MARGIN - d_k(q)) / GAP_SCALE      every pair of the collision model (:mod:`.model`)
    REGULAR (q - q0)                                 near the start

``d_k`` the pairs' signed distances: a squared hinge keeps the problem smooth and solvable from a
start deep inside the object, where hard constraints ``d_k >= gap_k`` leave SQP methods no feasible
step. A posture is accepted only with every tip within ``TIP_TOL`` and every gap kept;
with ``u_i, t_i`` a sphere tip's centre and ``x_i + r c_i``, or a point of a face tip and ``x_i``:
where the start posture puts the contact, projected onto the face's plane, or the face's centroid
when that falls off the face. The pairs are added lazily: each round keeps only the pairs
closer than ``ACTIVE`` at its start, and a round whose answer leaves a dropped pair too close adds it
and goes again. A round stops as soon as its posture is accepted (every tip within ``TIP_TOL / 2``,
every active pair ``MARGIN / 2`` beyond its gap), and gives up after ``PROBE`` evaluations when the
deepest pair is still more than ``HOPELESS`` inside and has not come out by a third of its depth at
the round's start. Measured on the UR5 + Allegro mustard and drill configs (221 starts): every
posture eventually found was at least 3 mm ahead of that line, and 148 of the 211 starts that
failed were behind it. A new round follows only when the last one took the deepest pair at least
``STALLED`` of the way to done (the whole-robot repairs that fail there sit at ~3 mm for rounds on
end; the ones that succeed close 37 % or more per round). What it proves: nothing about the postures it does not find (a local method); what
it finds is checked by the separating planes (:mod:`.certificate`) and by the independent check
(:mod:`.check`), never trusted.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .model import CollisionModel

__all__ = ["MARGIN", "ACTIVE", "Repair", "repair_posture"]

MARGIN = 5e-4    # m: what the optimizer keeps beyond each pair's gap (the certificate's slack for GJK's tolerance)
ACTIVE = 0.03    # m: pairs closer than this at a round's start are constraints of that round
ROUNDS = 4       # lazy rounds at most, each with a quarter of the evaluations
HOPELESS = 0.005  # m: a round that ends this far inside gives up (the start is in another basin)
PROBE = 12       # evaluations after which a round whose deepest pair has not come out by a third gives up
STALLED = 0.1    # a round that takes the deepest pair less than this share of the way to done ends the repair
TIP_TOL = 1e-5   # m: the fingertips' equality, as solved (the posture check's tolerance is 1e-4 m)
TIP_SCALE = 1e-5  # m: a fingertip residual of this size weighs as much as ...
GAP_SCALE = 1e-3  # m: ... a pair this much too close, and as ...
REGULAR = 1e-2    # ... a joint moved by 1 / REGULAR rad from the start
LEVER = 0.05     # m: the length that turns a face normal's error (rad) into metres


@dataclass
class Repair:
    """``angles`` (every free joint by name, or None), ``min_gap`` (the least ``d_k - gap_k`` over all
    pairs, m), ``tip_error`` (m), ``moved`` (``|q - q0|``, rad), ``rounds``, ``evaluations``, ``time`` (s),
    ``message``."""

    angles: dict | None
    min_gap: float
    tip_error: float
    moved: float
    rounds: int
    evaluations: int
    time: float
    message: str

    def to_dict(self) -> dict:
        return {"found": self.angles is not None, "min_gap": self.min_gap, "tip_error": self.tip_error,
                "moved": self.moved, "rounds": self.rounds, "evaluations": self.evaluations, "time": self.time,
                "message": self.message}


class _Tips:
    """The fingertip equalities of the module docstring, their values and Jacobians."""

    def __init__(self, cm: CollisionModel, contacts, angles: dict):
        import pinocchio as pin

        from ..robots.ik import _distance_to_polygon  # the contacts' own module (rexfs.robots imports this one)

        self.cm = cm
        model, data = cm.model, cm.data
        pin.framesForwardKinematics(model, data, cm.configuration(angles))
        self.frames, self.local, self.targets, self.normals = [], [], [], []
        for c in contacts:
            fid = model.getFrameId(c.face.link, pin.BODY)
            M = data.oMf[fid]
            x, n = np.asarray(c.point, float), np.asarray(c.normal, float)
            if hasattr(c.face, "radius"):
                u, t, nf = c.face.centre, x + c.face.radius * n, None
            else:  # the start's contact point on the face's plane, or the face's centroid when off it
                V, nf = c.face.vertices, c.face.normal
                u = M.rotation.T @ (x - M.translation)
                u = u - ((u - V.mean(0)) @ nf) * nf
                u, t = (u if _distance_to_polygon(u, V) < 1e-9 else V.mean(0)), x
            self.frames.append(fid)
            self.local.append(np.asarray(u, float))
            self.targets.append(t)
            self.normals.append(None if nf is None else (np.asarray(nf, float), n))

    def values(self, jacobian: bool):
        """The residuals (m) and, asked, their Jacobian in the free joints; after :meth:`CollisionModel.evaluate`
        (placements and joint Jacobians current)."""
        import pinocchio as pin

        cm = self.cm
        pin.updateFramePlacements(cm.model, cm.data)
        res, pts, joints = [], [], []
        for fid, u, t in zip(self.frames, self.local, self.targets):
            M = cm.data.oMf[fid]
            p = M.rotation @ u + M.translation
            res.append(p - t)
            pts.append(p)
            joints.append(cm.model.frames[fid].parentJoint)
        rows = [np.concatenate(res)]
        J = cm.point_jacobians(np.array(joints), np.array(pts)).reshape(-1, len(cm.free)) if jacobian else None
        Jrows = [J] if jacobian else []
        for fid, pair in zip(self.frames, self.normals):
            if pair is None:
                continue
            nf, c = pair
            M = cm.data.oMf[fid]
            w = M.rotation @ nf
            rows.append(LEVER * (w + c))
            if jacobian:  # d(R nf)/dq = -skew(R nf) Jw
                Jw = pin.getFrameJacobian(cm.model, cm.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[3:]
                Jw = cm._free_columns(Jw)
                Jrows.append(LEVER * -np.cross(w[:, None], Jw, axis=0))
        return np.concatenate(rows), (np.vstack(Jrows) if jacobian else None)


def repair_posture(cm: CollisionModel, contacts, angles: dict, *, max_evaluations: int = 300,
                   frozen=()) -> Repair:
    """The posture of the module docstring nearest ``angles`` (joint name -> value), or None; the
    joints named in ``frozen`` stay at their values in ``angles``."""
    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    chain = cm.chain
    joints = {j.name: j for j in chain.joints}
    lo = np.array([joints[n].lower for n in cm.free])
    hi = np.array([joints[n].upper for n in cm.free])
    full0 = np.clip(np.array([float(angles.get(n, 0.0)) for n in cm.free]), lo, hi)
    tips = _Tips(cm, contacts, dict(zip(cm.free, full0)))
    moving = np.array([n not in set(frozen) for n in cm.free])
    lo, hi, x0 = lo[moving], hi[moving], full0[moving]

    def posture(x):  # every free joint's value
        out = full0.copy()
        out[moving] = x
        return dict(zip(cm.free, out))
    need = cm.gaps + MARGIN
    evaluations = [0]
    cache = {}

    def at(x, rows=None):  # the pairs ``rows`` only (None: all)
        key = (x.tobytes(), None if rows is None else rows.tobytes())
        if key not in cache:
            cache.clear()
            evaluations[0] += 1
            d, grad, _ = cm.evaluate(posture(x), jacobian=True, rows=rows,
                                     below=None if rows is None else need[rows])  # the hinge's rows
            r, Jr = tips.values(jacobian=True)
            cache[key] = (d, grad[:, moving], r, Jr[:, moving])
        return cache[key]

    x = x0.copy()
    d, grad = at(x)[:2]
    fixed = np.linalg.norm(grad, axis=1) < 1e-12  # pairs no joint moves (a sphere tip held at its contact)
    stuck = np.flatnonzero(fixed & (d < cm.gaps))
    if len(stuck):
        k = stuck[np.argmin(d[stuck] - cm.gaps[stuck])]
        return Repair(None, float(d[k] - cm.gaps[k]), 0.0, 0.0, 0, evaluations[0], time.perf_counter() - t0,
                      f"{cm.pairs[k].first} meets {cm.pairs[k].second} by {(cm.gaps[k] - d[k]) * 1e3:.2f} mm "
                      "in every posture that touches the contacts")
    rounds, message, previous = 0, "", np.inf
    for rounds in range(1, ROUNDS + 1):
        active = np.flatnonzero((d - need < ACTIVE) & ~fixed)

        def residuals(x, a=active):
            d, grad, r, Jr = at(x, a)
            short = np.maximum(need[a] - d, 0.0)
            J = np.vstack([Jr / TIP_SCALE, np.where((short > 0)[:, None], -grad, 0.0) / GAP_SCALE,
                           REGULAR * np.eye(len(x))])
            return np.concatenate([r / TIP_SCALE, short / GAP_SCALE, REGULAR * (x - x0)]), J

        start, deep = evaluations[0], float((need[active] - d[active]).max(initial=0.0))

        def stop(x, a=active, start=start, deep=deep):  # least_squares' callback: done, or hopeless
            d, _, r, _ = at(x, a)
            short = float((need[a] - d).max(initial=-np.inf))
            if short <= MARGIN / 2 and (not len(r) or np.abs(r).max() <= TIP_TOL / 2):
                raise StopIteration
            if evaluations[0] - start >= PROBE and short > max(HOPELESS, 2 * deep / 3):
                raise StopIteration

        sol = least_squares(lambda x: residuals(x)[0], x, jac=lambda x: residuals(x)[1], bounds=(lo, hi),
                            method="trf", max_nfev=max_evaluations // ROUNDS, xtol=1e-12, ftol=1e-12,
                            callback=stop)
        x = np.clip(sol.x, lo, hi)
        d = at(x)[0]
        message = sol.message
        short = float((need[~fixed] - d[~fixed]).max(initial=-np.inf))
        if short <= MARGIN / 2 or short > HOPELESS:  # done, or too deep inside for a local method to get out
            break
        if previous - short < STALLED * (previous - MARGIN / 2):  # the round barely came closer: so will the next
            break
        previous = short
    d, _, r, _ = at(x)
    tip_error = float(np.abs(r).max()) if len(r) else 0.0
    min_gap = float((d - cm.gaps).min()) if len(d) else np.inf
    ok = tip_error <= TIP_TOL and min_gap >= 0
    return Repair({n: float(v) for n, v in posture(x).items()} if ok else None, min_gap, tip_error,
                  float(np.linalg.norm(x - x0)), rounds, evaluations[0], time.perf_counter() - t0,
                  "collision-free posture found" if ok else
                  f"no collision-free posture near the start (least gap {min_gap * 1e3:.2f} mm, fingertips off by "
                  f"{tip_error:.1e} m; least squares: {message})")
