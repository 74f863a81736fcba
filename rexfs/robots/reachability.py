"""The reachability of one contact combination by an arm with a hand (the grasp pipeline's step,
:mod:`rexfs.robots.pipeline`).

Reachability of one combination (a decomposition of eq. 18-21 into two BMIs, each solved by
Algorithm 1): (A) the hand alone with a floating palm, each fingertip face on its contact point with
the normals opposed (20-21), every assignment of contacts to fingers; (B) the arm to the palm pose
found by (A), position and orientation. (A) infeasible proves that no palm pose and finger posture
touches these contacts with that assignment; a failed (B) only rejects that palm pose, and (A) is
re-run with a new seed. The assignments are tried in the order of :func:`assignments` (the best
rigid fit of the fingertips first). The chosen answer is verified by forward kinematics of the full
chain, and again by pinocchio on the same URDF (:mod:`rexfs.robots.check`, the ``check`` block; a
posture it refutes is rejected with that reason).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["Reachability", "assignments", "reason"]


@dataclass
class Reachability:
    """Reachability of contact combinations for one robot (the module docstring's (A) and (B)):
    ``chain``, its ``palm`` link and fingertip ``faces``; ``halfspaces`` ``(k, 4)`` rows ``(h, d)``
    with ``h' p_palm >= d``; the BMIs' options ``attempts``, ``seed``, ``max_iter``, ``restarts``,
    ``clearance`` (the hand's, :class:`~.ik.IKProblem`) and ``link_halfspaces`` (both BMIs', e.g. the
    links above a table); ``max_assignments``: only the first of :func:`assignments` (None: all).

    The hand's postures come from its BMI (A), or, given ``hands(contacts)``
    (:meth:`~.clearance.CollisionGuard.hand_postures`), from the floating hand's collision-free search
    (:mod:`.floating`). ``accept(angles, contacts) -> (angles or None, block)``
    (:meth:`~.clearance.CollisionGuard.accept`) turns a verified posture into a collision-free one or
    rejects it; its block is the answer's ``collision``. The arm's BMI (B) is built once for every
    combination checked."""

    chain: object
    palm: str
    faces: tuple
    halfspaces: object = ()
    attempts: int = 3
    seed: int = 0
    max_iter: int = 20
    restarts: int = 4
    clearance: float | None = None
    link_halfspaces: tuple = ()
    max_assignments: int | None = None
    accept: object = None
    hands: object = None

    @cached_property
    def arm(self):
        from .ik import IKProblem

        return IKProblem(self.chain, self.palm, orientation=True, link_halfspaces=self.link_halfspaces)

    @cached_property
    def palm_halfspaces(self) -> list:
        return [(h[:3], h[3]) for h in np.asarray(self.halfspaces, float).reshape(-1, 4)]

    def check(self, points, normals) -> tuple[dict | None, list]:
        """Every assignment of the world ``points`` / outward ``normals`` to the faces, in the order of
        :func:`assignments`: ``(answer or None, tries)``; ``answer`` has ``joint_angles`` (all actuated
        joints), ``assignment`` (face index per contact), ``palm_position``, ``palm_rotation``, the FK
        errors and, when accepted, ``collision`` (the accepted posture's block); ``tries`` lists each
        attempt."""
        from .ik import Contact

        tries = []
        for perm in assignments(self.chain, self.palm, self.faces, points)[:self.max_assignments]:
            contacts = [Contact(self.faces[perm[i]], points[i], normals[i]) for i in range(len(points))]
            for a, (t, pose) in enumerate(self._hand_postures(contacts)):
                t = {"assignment": list(perm), "attempt": a, **t}
                tries.append(t)
                answer = None if pose is None else self._whole_robot(pose, contacts, t, a)
                if answer is not None:
                    return {"joint_angles": answer["joint_angles"], "assignment": list(perm), **answer}, tries
        return None, tries

    def _hand_postures(self, contacts):
        """(A): per attempt ``(try, (R_palm, p_palm, finger joints) or None)``."""
        if self.hands is not None:
            return _floating_postures(self.hands(contacts))
        from .ik import IKProblem

        hand = IKProblem(self.chain, None, contacts, self.palm_halfspaces, base_link=self.palm,
                         clearance=self.clearance, link_halfspaces=self.link_halfspaces)
        return _bmi_postures(hand, self.attempts, self.seed, self.max_iter, self.restarts)

    def _whole_robot(self, pose, contacts, t: dict, attempt: int) -> dict | None:
        """(B) and the checks for the hand's posture ``pose``: the arm to the palm pose, the accepted
        (collision-free) posture, the full chain's FK; None, with the reason in the try ``t``, when one
        fails."""
        from .ik import REACHABLE, IKProblem

        chain = self.chain
        Rb, pb, fingers = pose
        rb = self.arm.solve(pb, Rb, max_iter=self.max_iter, restarts=self.restarts, seed=self.seed + attempt)
        t.update(arm=rb.outcome, arm_sdp_calls=rb.sdp_calls, time=t["time"] + rb.time)
        if rb.outcome != REACHABLE:
            return None
        above = {j.name for j in chain.path_to(self.palm)}  # the arm's joints: the palm pose's
        angles = dict(rb.joint_angles)
        angles.update({n: v for n, v in fingers.items() if n in angles and n not in above})
        for j in chain.joints:
            if j.mimic is not None:
                angles[j.name] = chain.mimicked(j, angles)
        block = None
        if self.accept is not None and IKProblem(chain, None, contacts).verify(angles)[0]:
            repaired, block = self.accept(angles, contacts)
            t["collision"] = {k: block[k] for k in ("repair", "reason") if k in block}
            if repaired is None:
                t["reason"] = block["reason"]
                return None
            angles = repaired
        ok, perr, nerr, why = IKProblem(chain, None, contacts).verify(angles)  # full chain from the root
        palm_pose = chain.fk(angles)[self.palm]
        if not ok or any(h @ palm_pose[1] < d - 1e-7 for h, d in self.palm_halfspaces):
            t["reason"] = f"full-chain check failed: {why or 'palm half-space violated'}"
            return None
        answer = {"joint_angles": angles, "palm_position": palm_pose[1].tolist(),
                  "palm_rotation": palm_pose[0].tolist(), "position_error": perr, "normal_error": nerr}
        return {**answer, "collision": block} if block is not None else answer


def _bmi_postures(hand, attempts, seed, max_iter, restarts):
    """The hand BMI's postures (A): per attempt ``(try, (R_palm, p_palm, joints) or None)``; an
    infeasible relaxation ends the assignment (a proof)."""
    from .ik import REACHABLE, UNREACHABLE

    for a in range(attempts):
        ra = hand.solve(None, max_iter=max_iter, restarts=restarts, seed=seed + 97 * a)
        t = {"hand": ra.outcome, "hand_sdp_calls": ra.sdp_calls, "time": ra.time}
        if ra.outcome == UNREACHABLE:
            yield {**t, "reason": "hand relaxation infeasible for this assignment (proof)"}, None
            return
        yield t, ((*ra.base_pose, ra.joint_angles) if ra.outcome == REACHABLE else None)


def _floating_postures(found):
    """The floating hand's collision-free postures (:meth:`~.clearance.CollisionGuard.hand_postures`)
    as tries: ``hand`` "reachable" with a posture, "unknown" without (a local search proves nothing)."""
    for pose, rep in found:
        t = {"hand": "reachable" if pose is not None else "unknown", "floating": rep.to_dict(), "time": rep.time}
        yield ({**t, "reason": f"collision: the floating hand: {rep.message}"} if pose is None else t), pose


def assignments(chain, palm, faces, points) -> list:
    """Every assignment of contacts to fingers (``perm[i]``: the finger of contact ``i``), most
    promising first: ordered by how well the fingertips of the hand at mid-range joint angles fit
    the contact points after the best rigid motion (Kabsch's RMS residual). Only the order of the
    tries changes: every assignment is still tried before a combination is rejected."""
    mid = {j.name: (j.lower + j.upper) / 2 for j in chain.joints if j.kind != "fixed"}
    poses = chain.fk(mid)
    tips = np.array([poses[f.link][0] @ _centre(f) + poses[f.link][1] for f in faces])
    x = np.asarray(points, float)
    x = x - x.mean(0)

    def residual(perm):
        y = tips[list(perm)] - tips[list(perm)].mean(0)
        u, s, vt = np.linalg.svd(y.T @ x)  # min over rotations R of |R y - x|^2 = |x|^2 + |y|^2 - 2 (s1 + s2 +- s3)
        s[-1] *= np.sign(np.linalg.det(u @ vt))
        return float(max((x * x).sum() + (y * y).sum() - 2 * s.sum(), 0.0))

    return sorted(itertools.permutations(range(len(faces))), key=residual)


def _centre(face):
    """A fingertip's reference point in its link frame: a sphere's centre, a face's centroid."""
    return face.centre if hasattr(face, "centre") else face.vertices.mean(0)


def reason(tries, n_faces: int) -> str:
    """Why a combination was rejected, from its tries (proofs named as such)."""
    n_perm = len(list(itertools.permutations(range(n_faces))))
    hand_proofs = sum(t.get("hand") == "unreachable" for t in tries)
    if hand_proofs == n_perm:
        return f"unreachable (proof): the hand relaxation is infeasible for all {n_perm} finger assignments"
    if tries and all("floating" in t and t["hand"] != "reachable" for t in tries):
        return (f"no collision-free posture of the hand found from {len(tries)} palm starts (a local search: "
                "not a proof)")
    poses = [t for t in tries if t.get("hand") == "reachable"]
    if poses and all(t.get("arm") == "unreachable" for t in poses):
        return (f"the arm provably cannot reach any of the {len(poses)} palm poses the hand BMI found "
                "(other palm poses untested)")
    if any(t.get("arm") == "numerical_failure" or t.get("hand") == "numerical_failure" for t in tries):
        return "solver failure (numerical_failure) in a reachability BMI"
    return "no verified posture found (unknown)"
