"""Postures a position-controlled hand can execute: pregrasp -> grasp -> squeeze.

A hand whose joints are position-controlled with stiffness ``K`` (N m / rad; DexGraspBench's
``kp = 5`` by default; a prismatic joint's in N / m, 1000 by default) presses only where its targets lie beyond the object. At the grasp posture
``q`` the targets

    q_squeeze = q + K^-1 J(q)' f

make the motors' torques ``K (q_squeeze - q) = J' f`` balance the contact forces ``f`` the hand
should press with (``J``: the contact points' Jacobian in the hand's joints, from pinocchio; the
arm's joints and the palm are held).

**The grip force** ``f`` is the internal force (``G f = 0``: no net force or moment on the object)
that holds the task best. Under a load ``w`` the object moves a little and the joints' springs answer:
the forces become ``f + B w`` (:func:`response`, the hand's stiffness model). The grip is the internal
force whose forces at every vertex of W_R, and at none, stay inside each contact's friction pyramid
(``FACETS`` faces, inscribed in the cone) with the largest ``margin`` (N): the least normal force and
pyramid-face slack over contacts and vertices, each normal force at most ``CAP`` x rho (rho: the
certified optimum, what the best force distribution needs; the springs' distribution is not the
best). An LP (HiGHS). When no such force keeps a positive margin (or the posture is singular), the
grip falls back to the internal force with every normal force at most rho and the largest least
normal force: it holds the object by itself, whatever the springs do with W_R. ``grip.rule`` says
which, and ``grip.holds`` whether the stiffness model held (None: singular, e.g. a parallel
gripper's one motor; the pipeline's ``[pipeline] hold`` rejects a posture where it is False). When
no internal force presses every contact either (``min_normal <= 0``: the contacts cannot squeeze the
object on their own, e.g. a grasp that leans on gravity), the squeeze is the grasp posture.

**The pregrasp** opens each fingertip back by ``distance`` (m) along its contact's outward normal
(or by a half, a quarter of it, the first the hand can make: ``pregrasp_distance`` says which), the
palm and the arm held, with every hand link clear of the object, the table and the other links (the
floating hand's repair, :mod:`.floating`, with the palm's joints frozen); None when none is found.
"""

from __future__ import annotations

import numpy as np

__all__ = ["STIFFNESS", "SLIDE_STIFFNESS", "PREGRASP", "FACETS", "grip_force", "grip_share", "squeeze_postures"]

STIFFNESS = 5.0   # N m / rad: every revolute hand joint's position gain (DexGraspBench's kp)
SLIDE_STIFFNESS = 1000.0  # N / m: every prismatic one's (a parallel gripper's fingers)
PREGRASP = 0.01   # m: how far the pregrasp opens each fingertip back along its contact's normal
FACETS = 8        # faces of the friction pyramid inscribed in each cone
CAP = 2.0         # the grip that holds W_R presses each contact with at most CAP x rho
HOLDS = ("the internal force (G f = 0) whose forces f + B w, with the hand's stiffness response B, keep the "
         "largest margin in the friction pyramids at every W_R vertex, each normal force <= 2 rho")
INTERNAL = ("the internal force (G f = 0) in the friction pyramids with every normal force <= rho that "
            "maximizes the least normal force")


def _tangents(n):
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _skew(r) -> np.ndarray:
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


def grasp_map(points, origin) -> np.ndarray:
    """``G`` (6, 3m): the net wrench about ``origin`` of the contact forces ``f`` (m, 3) is ``G f.ravel()``."""
    X = np.asarray(points, float) - np.asarray(origin, float)
    return np.vstack([np.hstack([np.eye(3)] * len(X)), np.hstack([_skew(r) for r in X])])


def response(J, stiffness, points, origin) -> np.ndarray | None:
    """``B`` (3m, 6): how the contact forces change when a wrench ``w`` (about ``origin``) loads an
    object held by a position-controlled hand, ``f(w) = f_squeeze + B w``: the stiffness model of a
    grasp (Cutkosky and Kao, IEEE T-RA 1989) with rigid links, contacts that stick, and the palm held.
    The fingertips are springs of stiffness ``K_c = (J K^-1 J')^-1`` (``J`` (3m, n): the contact points'
    Jacobian in the hand's joints, ``K`` their stiffnesses ``stiffness`` (n,)); the object moves by the
    twist ``d = (G K_c G')^-1 w`` that balances ``w``, and ``B = -K_c G' (G K_c G')^-1``. None when the
    fingertips or the grasp have no stiffness in some direction (a singular posture)."""
    J = np.asarray(J, float)
    try:
        Kc = np.linalg.inv(J @ (J.T / np.asarray(stiffness, float)[:, None]))
        G = grasp_map(points, origin)
        B = -Kc @ G.T @ np.linalg.inv(G @ Kc @ G.T)
    except np.linalg.LinAlgError:
        return None
    return B if np.all(np.isfinite(B)) else None


def grip_force(points, normals, mu, rho: float, loads=None) -> tuple[np.ndarray | None, float]:
    """``(f, margin)``: the grip force of the module docstring (``f`` (m, 3), N, the force each contact
    applies to the object, world frame) for contacts at ``points`` with outward ``normals`` and
    friction ``mu`` (one per contact), or ``(None, 0)`` when the LP fails. Without ``loads``: the
    internal force with every normal force at most ``rho`` that maximizes the least normal force
    (``margin``). With ``loads = (B, W)`` (:func:`response`, and the W_R vertices ``W`` (k, 6) about
    its origin): the internal force whose forces ``f + B w`` at every vertex ``w`` and at none keep the
    largest ``margin`` (N) -- the least, over contacts and vertices, of the normal force and of each
    pyramid face's slack -- with every normal force at most ``CAP`` x ``rho``."""
    from ..solvers import LPProblem, solve_lp
    from ..solvers.status import OPTIMAL

    X, N = np.asarray(points, float), np.asarray(normals, float)
    mu = np.broadcast_to(np.asarray(mu, float), (len(X),))
    m = len(X)
    nv = 3 * m + 1  # forces, then the margin t
    A_eq = np.hstack([grasp_map(X, X.mean(0)), np.zeros((6, 1))])
    if loads is None:
        shifts, cap, slack = [np.zeros(3 * m)], float(rho), False
    else:
        B, W = loads
        shifts, cap, slack = [np.zeros(3 * m)] + [B @ w for w in np.atleast_2d(W)], CAP * float(rho), True
    rows, rhs = [], []
    for i in range(m):
        inward = -N[i] / np.linalg.norm(N[i])
        u, v = _tangents(inward)
        block = slice(3 * i, 3 * i + 3)
        faces = [np.cos(2 * np.pi * k / FACETS) * u + np.sin(2 * np.pi * k / FACETS) * v - mu[i] *
                 np.cos(np.pi / FACETS) * inward for k in range(FACETS)]  # face' f <= 0: the inscribed pyramid
        limits = [(face, 0.0, slack) for face in faces] + [(-inward, 0.0, True), (inward, cap, False)]
        for shift in shifts:  # at each load, shift = B w: a' (f + shift) + t <= b (t on the margin rows)
            for a, b, with_margin in limits:
                row = np.zeros(nv)
                row[block], row[-1] = a, float(with_margin)
                rows.append(row)
                rhs.append(b - float(a @ shift[block]))
    cost = np.zeros(nv)
    cost[-1] = -1.0
    res = solve_lp(LPProblem(cost, np.array(rows), np.array(rhs), A_eq, np.zeros(6), [(None, None)] * nv))
    if res.status != OPTIMAL:
        return None, 0.0
    return res.x[:-1].reshape(m, 3), float(res.x[-1])


def grip_share(points, normals, mu) -> float:
    """The largest least normal force, as a share of the largest, of an internal force of contacts at
    ``points`` with outward ``normals`` and friction ``mu`` (:func:`grip_force` without loads, which
    is homogeneous: the share does not depend on rho): 0 when the contacts cannot squeeze the object
    on their own, 1 when some internal force presses every contact equally. The pipeline's
    ``[pipeline] min_grip`` test, before the hand is asked."""
    return max(0.0, grip_force(points, normals, mu, 1.0)[1])  # 0.0, never -0.0


def squeeze_postures(guard, contacts, angles: dict, mu, rho: float, wrenches=None, *, stiffness: float = STIFFNESS,
                     slide_stiffness: float = SLIDE_STIFFNESS, distance: float = PREGRASP) -> dict:
    """The ``postures`` block of a chosen grasp (module docstring): ``grasp``, ``squeeze`` and
    ``pregrasp`` (every actuated joint, rad or m; the pregrasp None when not found), ``stiffness``,
    ``pregrasp_distance``, ``grip`` (the forces, N, world frame, the margin and the rule that chose
    them, and ``holds``: whether the hand's stiffness model holds every W_R vertex from some grip --
    None when it is singular or no W_R is given) and the hand's ``joints`` (the ones that move).
    ``guard``: the job's
    :class:`~.clearance.CollisionGuard` (its pinocchio model and floating hand); ``wrenches``: W_R in
    the world frame (a :class:`~rexfs.problem.wrench_set.WrenchSet`; None: the grip that holds the
    object by itself)."""
    import pinocchio as pin

    from ..collision.repair import repair_posture
    from .floating import FLOAT_JOINTS
    from .ik import Contact

    cm, chain, palm = guard.model, guard.chain, guard.palm
    above = {j.name for j in chain.path_to(palm)}
    hand = [n for n in cm.free if n not in above]
    X = np.array([c.point for c in contacts], float)
    N = np.array([c.normal for c in contacts], float)
    cm.evaluate(angles, jacobian=True, rows=[])  # pinocchio's joint Jacobians at the grasp posture
    joints = [cm.model.frames[cm.model.getFrameId(c.face.link, pin.BODY)].parentJoint for c in contacts]
    J = cm.point_jacobians(np.array(joints), X)  # (m, 3, free)
    index = {n: k for k, n in enumerate(cm.free)}
    K = np.array([slide_stiffness if chain.joint(n).kind == "prismatic" else stiffness for n in hand])
    f, least, rule, holds = None, 0.0, INTERNAL, None
    if wrenches is not None:
        B = response(J[:, :, [index[n] for n in hand]].reshape(-1, len(hand)), K, X, wrenches.origin)
        if B is not None:
            f, least = grip_force(X, N, mu, rho, loads=(B, wrenches.vertices))
            rule, holds = HOLDS, f is not None and least > 0
        if f is None or least <= 0:
            f, least, rule = None, 0.0, INTERNAL
    if f is None:
        f, least = grip_force(X, N, mu, rho)
    squeeze = dict(angles)
    if f is not None and least > 0:
        tau = np.einsum("kdn,kd->n", J, f)
        for n, k in zip(hand, K):
            j = chain.joint(n)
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
            "grip": {"forces": None if f is None else f.tolist(), "rule": rule, "margin": least, "holds": holds,
                     "min_normal": 0.0 if f is None else float(np.min(np.einsum("kd,kd->k", -f, N) /
                                                                      np.linalg.norm(N, axis=1)))}}
