"""Postures a position-controlled hand can execute: pregrasp -> grasp -> squeeze.

A hand whose joints are position-controlled with stiffness ``K`` (N m / rad; DexGraspBench's
``kp = 5`` by default; a prismatic joint's in N / m, 1000 by default) presses only where its targets lie beyond the object. At the grasp posture
``q`` the targets

    q_squeeze = q + K^-1 J(q)' f

make the motors' torques ``K (q_squeeze - q) = J' f`` balance the contact forces ``f`` the hand
should press with (``J``: the contact points' Jacobian in the hand's joints, from pinocchio; the
arm's joints and the palm are held).

**The grip force** ``f`` is the plan's internal force with the most margin: the forces that balance
each other (``G f = 0``: no net force or moment on the object), inside each contact's friction cone
(an inscribed pyramid of ``FACETS`` faces), each normal force at most rho (the certified optimum,
the largest force the plan needs for any wrench of W_R), and the smallest normal force as large as
possible (an LP, HiGHS). A squeeze with it holds the object by itself and leaves every contact
pressing, so the wrenches of W_R are carried by changes of the contact forces about it. When no
internal force presses every contact (``min_normal <= 0``: the contacts cannot squeeze the object
on their own, e.g. a grasp that leans on gravity), the squeeze is the grasp posture.

**The pregrasp** opens each fingertip back by ``distance`` (m) along its contact's outward normal
(or by a half, a quarter of it, the first the hand can make: ``pregrasp_distance`` says which), the
palm and the arm held, with every hand link clear of the object, the table and the other links (the
floating hand's repair, :mod:`.floating`, with the palm's joints frozen); None when none is found.
"""

from __future__ import annotations

import numpy as np

__all__ = ["STIFFNESS", "SLIDE_STIFFNESS", "PREGRASP", "FACETS", "grip_force", "squeeze_postures"]

STIFFNESS = 5.0   # N m / rad: every revolute hand joint's position gain (DexGraspBench's kp)
SLIDE_STIFFNESS = 1000.0  # N / m: every prismatic one's (a parallel gripper's fingers)
PREGRASP = 0.01   # m: how far the pregrasp opens each fingertip back along its contact's normal
FACETS = 8        # faces of the friction pyramid inscribed in each cone


def _tangents(n):
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def grip_force(points, normals, mu, rho: float) -> tuple[np.ndarray | None, float]:
    """``(f, min_normal)``: the internal force of the module docstring (``f`` (m, 3), N, the force
    each contact applies to the object; world frame) for contacts at ``points`` with outward
    ``normals`` and friction ``mu`` (one per contact), or ``(None, 0)`` when the LP fails."""
    from ..solvers import LPProblem, solve_lp
    from ..solvers.status import OPTIMAL

    X, N = np.asarray(points, float), np.asarray(normals, float)
    mu = np.broadcast_to(np.asarray(mu, float), (len(X),))
    m = len(X)
    c = X.mean(0)
    nv = 3 * m + 1  # forces, then t
    A_eq = np.zeros((6, nv))
    for i in range(m):
        A_eq[:3, 3 * i:3 * i + 3] = np.eye(3)
        r = X[i] - c
        A_eq[3:, 3 * i:3 * i + 3] = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    rows, rhs = [], []
    for i in range(m):
        inward = -N[i] / np.linalg.norm(N[i])
        u, v = _tangents(inward)
        block = slice(3 * i, 3 * i + 3)
        for k in range(FACETS):  # d' f <= mu cos(pi / FACETS) inward' f: the inscribed pyramid
            d = np.cos(2 * np.pi * k / FACETS) * u + np.sin(2 * np.pi * k / FACETS) * v
            row = np.zeros(nv)
            row[block] = d - mu[i] * np.cos(np.pi / FACETS) * inward
            rows.append(row)
            rhs.append(0.0)
        row = np.zeros(nv)
        row[block], row[-1] = -inward, 1.0  # t <= inward' f
        rows.append(row)
        rhs.append(0.0)
        row = np.zeros(nv)
        row[block] = inward  # inward' f <= rho
        rows.append(row)
        rhs.append(float(rho))
    cost = np.zeros(nv)
    cost[-1] = -1.0
    res = solve_lp(LPProblem(cost, np.array(rows), np.array(rhs), A_eq, np.zeros(6), [(None, None)] * nv))
    if res.status != OPTIMAL:
        return None, 0.0
    return res.x[:-1].reshape(m, 3), float(res.x[-1])


def squeeze_postures(guard, contacts, angles: dict, mu, rho: float, *, stiffness: float = STIFFNESS,
                     slide_stiffness: float = SLIDE_STIFFNESS, distance: float = PREGRASP) -> dict:
    """The ``postures`` block of a chosen grasp (module docstring): ``grasp``, ``squeeze`` and
    ``pregrasp`` (every actuated joint, rad or m; the pregrasp None when not found), ``stiffness``,
    ``pregrasp_distance``, ``grip`` (the forces, N, world frame, and the least normal force) and the
    hand's ``joints`` (the ones that move). ``guard``: the job's
    :class:`~.clearance.CollisionGuard` (its pinocchio model and floating hand)."""
    import pinocchio as pin

    from ..collision.repair import repair_posture
    from .floating import FLOAT_JOINTS
    from .ik import Contact

    cm, chain, palm = guard.model, guard.chain, guard.palm
    above = {j.name for j in chain.path_to(palm)}
    hand = [n for n in cm.free if n not in above]
    X = np.array([c.point for c in contacts], float)
    N = np.array([c.normal for c in contacts], float)
    f, least = grip_force(X, N, mu, rho)
    squeeze = dict(angles)
    if f is not None and least > 0:
        cm.evaluate(angles, jacobian=True, rows=[])  # pinocchio's joint Jacobians at the grasp posture
        joints = [cm.model.frames[cm.model.getFrameId(c.face.link, pin.BODY)].parentJoint for c in contacts]
        J = cm.point_jacobians(np.array(joints), X)  # (m, 3, free)
        tau = np.einsum("kdn,kd->n", J, f)
        index = {n: k for k, n in enumerate(cm.free)}
        for n in hand:
            j = chain.joint(n)
            k = slide_stiffness if j.kind == "prismatic" else stiffness
            squeeze[n] = float(np.clip(angles[n] + tau[index[n]] / k, j.lower, j.upper))
        for j in chain.joints:
            if j.mimic is not None:
                squeeze[j.name] = chain.mimicked(j, squeeze)
    pregrasp, why, opened = None, "no floating hand", 0.0
    if guard.floating is not None:
        R, p = chain.fk(angles)[palm]
        turn, start = guard.floating.angles(R, p, {n: angles[n] for n in hand})
        for back_by in (distance, distance / 2, distance / 4):  # as far back as the hand can open
            back = [Contact(c.face, np.asarray(c.point, float) + back_by * np.asarray(c.normal, float), c.normal)
                    for c in contacts]
            rep = repair_posture(guard.floating.model(turn), back, start, frozen=FLOAT_JOINTS)
            why = rep.message
            if rep.angles is not None:
                pregrasp, opened = {**angles, **{n: v for n, v in rep.angles.items() if n not in FLOAT_JOINTS}}, back_by
                for j in chain.joints:
                    if j.mimic is not None:
                        pregrasp[j.name] = chain.mimicked(j, pregrasp)
                break
    return {"stiffness": stiffness, "slide_stiffness": slide_stiffness, "pregrasp_distance": opened, "joints": hand,
            "grasp": dict(angles), "squeeze": squeeze, "pregrasp": pregrasp,
            "pregrasp_message": why if pregrasp is None else "collision-free",
            "grip": {"forces": None if f is None else f.tolist(), "min_normal": least,
                     "rule": "the internal force (G f = 0) in the friction pyramids with every normal force "
                             "<= rho that maximizes the least normal force"}}
