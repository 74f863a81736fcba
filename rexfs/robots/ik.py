"""Inverse kinematics as BMIs in maximal coordinates (sec. 3.2 of Dai-Majumdar-Tedrake, eq. 18-21),
solved by the sequential SDP of :mod:`rexfs.bmi` (Algorithm 1).

Unknowns: per link (below the root, whose pose is the identity) a quaternion ``q`` and a position
``p`` (world frame); per revolute joint ``(c, s) = (cos theta/2, sin theta/2)``. Constraints:

* (18a) ``p_child = p_parent + R(q_parent) p_origin``; (18b) ``q_child = q_parent (x) q_origin (x)
  (c + s a)`` for the joint axis ``a`` (the paper's ``z_theta = c + s k`` with the axis frame's z along
  ``a``), ``q_child = q_parent (x) q_origin`` for fixed joints; (18c) ``q' q = 1`` for every link;
* (19a) ``c^2 + s^2 = 1``; (19b) ``c``, ``s`` in the ranges of ``cos``, ``sin`` over ``theta/2 in
  [lower/2, upper/2]``, plus the chord of that arc (a valid linear cut: the arc's convex hull is the
  unit disc on the arc's side of the chord), which is what makes joint limits bite in the relaxation;
* target: ``p_link = target`` (the palm centre), and ``R(q_link) = rotation`` when asked; relaxed to
  ``|p_link - target| <= POS_TOL``, ``|R(q_link) - rotation|_F <= ROT_BALL`` to prove unreachability;
* (20)-(21) contacts: a finger face (polygon ``v_k`` on a link, outward normal ``n``) touching an
  object point ``x`` whose outward normal is ``c``: ``v_k^w = p_j + R(q_j) v_k``, ``sum alpha_k v_k^w =
  x``, ``sum alpha_k = 1``, ``alpha >= 0``, and ``R(q_j) n + c = 0``;
* optional half-spaces ``h' p_link >= d`` (e.g. the palm centre above an object's top).

The half angles make every quaternion sign unique (joint ranges below 4 pi), so the relaxation sees
no double cover. Outcomes: ``reachable`` -- joint angles ``theta = 2 atan2(s, c)`` within the
limits, verified by this module's forward kinematics (target to ``POS_TOL`` m, contact normals to
``ROT_TOL`` rad, contact points on their faces to ``POS_TOL``); ``unreachable`` -- the SDP relaxation
is infeasible, a proof: with a target, that no posture within the joint limits comes within
``POS_TOL`` m (and, with an orientation, ``ROT_TOL`` rad) of it, so a posture that a least-squares
solver finds within those tolerances would contradict it; contacts are proved impossible exactly
(no tolerance); ``unknown`` -- neither; ``numerical_failure`` -- the SDP solver failed.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..bmi import Program, solve_bmi
from ..errors import InputError
from ..spatial import quat_from_matrix, quat_mul, quat_rotation
from ..status import FEASIBLE, INFEASIBLE, NUMERICAL_FAILURE, REACHABLE, UNKNOWN, UNREACHABLE
from .chain import Chain
from .finger_contacts import Contact, FingerFace, FingerSphere, distance_to_polygon

__all__ = ["FingerFace", "FingerSphere", "Contact", "IKResult", "IKProblem", "REACHABLE", "UNREACHABLE", "UNKNOWN",
           "POS_TOL", "ROT_TOL", "ROT_BALL", "half_angle_box"]

POS_TOL, ROT_TOL = 1e-4, 1e-3  # m, rad: what "reachable" and "unreachable" are measured to
ROT_BALL = float(2 * np.sqrt(2) * np.sin(ROT_TOL / 2))  # |R - R_t|_F at rotation angle ROT_TOL
_distance_to_polygon = distance_to_polygon  # the name rexfs.collision.repair imports


def half_angle_box(lower: float, upper: float):
    """Ranges of ``cos(t)``, ``sin(t)`` for ``t in [lower/2, upper/2]`` and the chord cut
    ``(g, h)``: ``g' (c, s) >= h`` on the arc."""
    a, b = lower / 2.0, upper / 2.0
    ts = [a, b] + [k * np.pi / 2 for k in range(-4, 5) if a < k * np.pi / 2 < b]
    cs, ss = np.cos(ts), np.sin(ts)
    mid = (a + b) / 2.0
    g = np.array([np.cos(mid), np.sin(mid)])  # the chord's normal, toward the arc's middle
    h = float(np.cos((b - a) / 2.0))          # distance of the chord from the centre (signed)
    return (float(cs.min()), float(cs.max())), (float(ss.min()), float(ss.max())), (g, h)


@dataclass
class IKResult:
    """``outcome`` (reachable / unreachable / unknown / numerical_failure); ``joint_angles`` by joint
    name (rad; only for reachable); ``position_error`` (m) and ``normal_error`` (rad) of the verified
    pose; ``sdp_calls``, ``time`` (s), ``t_history`` (Lemma 1), ``message``."""

    outcome: str
    joint_angles: dict | None
    sdp_calls: int
    time: float
    message: str
    t_history: list = field(default_factory=list)
    position_error: float | None = None
    normal_error: float | None = None
    inexact_sdp_calls: int = 0
    base_pose: tuple | None = None   # (R, p) of a floating base link, for reachable answers

    def to_dict(self) -> dict:
        return {"outcome": self.outcome,
                "joint_angles": None if self.joint_angles is None else {k: float(v) for k, v in
                                                                          self.joint_angles.items()},
                "sdp_calls": int(self.sdp_calls), "time": float(self.time), "message": self.message,
                "t_history": [float(t) for t in self.t_history],
                "position_error": self.position_error, "normal_error": self.normal_error,
                "inexact_sdp_calls": int(self.inexact_sdp_calls)}


class IKProblem:
    """The BMI of eq. (18)-(21) for ``chain``, built and lifted once; :meth:`solve` changes only the
    target (the right-hand side), so a reachability map costs one build.

    ``target_link``: the link whose frame origin must reach the target (``None``: no target).
    ``contacts``: :class:`Contact` list (fixed object points and normals). ``halfspaces``: pairs
    ``(h, d)`` meaning ``h' p >= d`` for the target link's origin (or, without a target, the floating
    base's). ``orientation``: also ``R(q_target_link) = rotation`` (given to :meth:`solve`).
    ``base_link``: a link below the root whose pose becomes free (quaternion + position): the hand
    alone with a floating palm. ``clearance`` (m): every link origin from the base to a contact's
    link at least this far outside that contact's tangent plane, ``n' (p - x) >= clearance`` (linear;
    the finger's joint-to-joint segments then lie outside the half-space, so off a convex object).
    ``link_halfspaces``: triples ``(h, d, links)`` meaning ``h' p_link >= d`` for each named link the
    program places (linear; e.g. every link's origin above a table). Only the joints on the root
    paths of the links involved are unknowns; the others are reported as 0.
    """

    def __init__(self, chain: Chain, target_link: str | None = None, contacts=(), halfspaces=(), *,
                 orientation: bool = False, base_link: str | None = None, clearance: float | None = None,
                 link_halfspaces=()):
        self.chain = chain
        links = self._check_links(target_link, contacts, base_link)
        above = {j.name for j in chain.path_to(self.base_link)}
        self.joints = tuple(j for j in chain.subtree_joints(links) if j.name not in above)
        prog = Program()
        self.half, self.slides = {}, {}
        self.pose = self._place_links(prog)  # (18)-(19)
        self._constrain_contacts(prog, clearance, above)  # (20)-(21)
        self._constrain_halfspaces(prog, halfspaces, link_halfspaces, orientation)
        self.orientation = bool(orientation)
        self.base_program = prog  # everything but the target
        self._lift(prog)

    def _check_links(self, target_link, contacts, base_link) -> list[str]:
        """Set the target link, the contacts and the base link (checked against the chain); returns the
        links the program places (the target's first, then the contacts')."""
        chain = self.chain
        self.target_link = None if target_link is None else chain.check_link(target_link, "target link")
        self.contacts = tuple(contacts)
        for c in self.contacts:
            chain.check_link(c.face.link, "finger-face link")
        links = ([self.target_link] if self.target_link else []) + [c.face.link for c in self.contacts]
        if not links:
            raise InputError("IK needs a target link or at least one contact")
        self.base_link = chain.root if base_link is None else chain.check_link(base_link, "base link")
        self.floating = self.base_link != chain.root
        for link in links:
            if link != self.base_link and self.base_link not in {j.parent for j in chain.path_to(link)}:
                raise InputError(f"{chain.urdf}: link {link!r} is not below the base link {self.base_link!r}")
        return links

    def _place_links(self, prog: Program) -> dict:
        """Every placed link's pose ``(quaternion, position)`` (expressions) by eq. (18)-(19), joint by joint
        from the base link's: a free unit quaternion and position when floating, else the root frame."""
        if self.floating:  # a free pose for the base link: unit quaternion and position
            qb, pb = prog.new_vars(4, f"q[{self.base_link}]"), prog.new_vars(3, f"p[{self.base_link}]")
            prog.add_eq(qb @ qb - 1.0)
        else:
            qb, pb = np.array([1.0, 0.0, 0.0, 0.0], dtype=object), np.zeros(3, dtype=object)
        pose = {self.base_link: (qb, pb)}
        for j in self.joints:
            pose[j.child] = self._place_joint(prog, j, *pose[j.parent])
        return pose

    def _place_joint(self, prog: Program, j, qp, pp):
        """The child link's pose of joint ``j`` from its parent's ``(qp, pp)``: position by (18a) (moved
        along the axis for a prismatic joint), orientation by (18b)-(18c) for a revolute one (its half
        angles in the box (19), the arc's chord and the RLT products of the bounds), else the parent's
        rotated by the joint origin (linear: no new variables)."""
        m = quat_mul(qp, quat_from_matrix(j.origin_R))  # linear in q_parent
        p = prog.new_vars(3, f"p[{j.child}]")
        Rp = quat_rotation(qp)
        if j.kind == "prismatic":
            d = self._slide(prog, j)  # (18a) moved by d along the axis
            prog.add_eq(p - pp - Rp @ j.origin_p - np.array([d * u for u in self._axis(prog, j, Rp)], dtype=object))
        else:
            prog.add_eq(p - pp - Rp @ j.origin_p)  # (18a)
        if j.kind != "revolute":
            return m, p  # fixed or prismatic: the child's quaternion is linear in the parent's
        cs = prog.new_vars(2, f"cs[{j.name}]")
        self.half[j.name] = cs
        qa = quat_mul(m, np.array([0.0, *j.axis], dtype=object))
        rot = np.array([mi * cs[0] + ai * cs[1] for mi, ai in zip(m, qa)], dtype=object)  # (18b)
        prog.add_eq(cs @ cs - 1.0)  # (19a)
        (clo, chi), (slo, shi), (g, h) = half_angle_box(j.lower, j.upper)
        prog.add_ineq([cs[0] - clo, chi - cs[0], cs[1] - slo, shi - cs[1]])  # (19b)
        prog.add_ineq(g[0] * cs[0] + g[1] * cs[1] - h)  # chord of the arc
        # valid products of the bounds (RLT): they cap the lifted second moments of c, s
        prog.add_ineq([(cs[0] - clo) * (chi - cs[0]), (cs[1] - slo) * (shi - cs[1])])
        if all(isinstance(v, float) for v in qp):
            return rot, p  # linear in (c, s): no new variables, (18c) is (19a)
        q = prog.new_vars(4, f"q[{j.child}]")
        prog.add_eq(q - rot)
        prog.add_eq(q @ q - 1.0)  # (18c)
        return q, p

    def _constrain_contacts(self, prog: Program, clearance: float | None, above: set) -> None:
        """Each contact's face on its point and normal, (20)-(21); with ``clearance``, the finger's joint
        frames (below the base link: not in ``above``) outside the contact's tangent plane."""
        for c in self.contacts:
            q, p = self.pose[c.face.link]
            c.face.constrain(prog, quat_rotation(q), p, c.point, c.normal)
            if clearance is not None:
                n, x = np.asarray(c.normal, float), np.asarray(c.point, float)
                for j in self.chain.path_to(c.face.link):
                    if j.name not in above:
                        prog.add_ineq(n @ (self.pose[j.child][1] - x) - float(clearance))

    def _constrain_halfspaces(self, prog: Program, halfspaces, link_halfspaces, orientation: bool) -> None:
        """``h' p_link >= d`` for the named links of ``link_halfspaces`` the program places, and ``h' p >= d``
        for ``halfspaces`` on the target link's origin (without a target, the floating base's)."""
        pose = self.pose
        for h, d, links in link_halfspaces:
            for link in links:
                if link in pose and any(not isinstance(v, float) for v in pose[link][1]):
                    prog.add_ineq(np.asarray(h, float) @ pose[link][1] - float(d))
        if self.floating and self.target_link is None:
            for h, d in halfspaces:  # on the floating base's origin
                prog.add_ineq(np.asarray(h, float) @ pose[self.base_link][1] - float(d))
            halfspaces = ()
        if self.target_link is not None:
            _, p = pose[self.target_link]
            for h, d in halfspaces:
                prog.add_ineq(np.asarray(h, float) @ p - float(d))
        elif halfspaces or orientation:
            raise InputError("half-spaces and orientations constrain the target link; give target_link")

    def _lift(self, prog: Program) -> None:
        """The programs :meth:`solve` uses, lifted once each for a target placeholder 0 (only right-hand
        sides change per target), and the bound ``x_bound`` on their variables."""
        # the exact target (equalities), which finds accurate postures, and the target relaxed to the
        # tolerance balls, whose infeasibility proves "no posture within POS_TOL m / ROT_TOL rad": the
        # same tolerances that make a posture "reachable"
        self.exact = self._with_target(np.zeros(3), np.zeros((3, 3)), ball=False) if self.target_link else prog
        self.lifted = self.exact.lift()
        self.ball = self.ball_lifted = None
        if self.target_link is not None:
            self.ball = self._with_target(np.zeros(3), np.zeros((3, 3)), ball=True)
            self.ball_lifted = self.ball.lift()
        # a bound on every relaxed variable, for checking reduced-accuracy Farkas rays: quaternions,
        # half angles and their lifted products lie in [-1, 1] (unit-trace blocks); positions within
        # the summed link offsets of the root (|R(Q) v| <= |v| for a relaxed rotation). Only for a
        # fixed root without contacts (their alpha-vertex products have no such bound).
        self.x_bound = None
        if not self.floating and not self.contacts:
            self.x_bound = max(1.0, float(sum(np.linalg.norm(j.origin_p) for j in self.joints))) * (1 + 1e-9)

    def _slide(self, prog: Program, j):
        """A prismatic joint's displacement ``d`` (m): a new variable in ``[lower, upper]`` (with the
        RLT product of its bounds), or, for a mimic, affine in its source's (the source comes first
        in topological order only when it is an ancestor, so a sibling source is created on demand)."""
        if j.mimic is not None:
            source, multiplier, offset = j.mimic
            d = multiplier * self._slide(prog, self.chain.joint(source)) + offset
            prog.add_ineq([d - j.lower, j.upper - d])
            return d
        if j.name not in self.slides:
            (d,) = prog.new_vars(1, f"d[{j.name}]")
            prog.add_ineq([d - j.lower, j.upper - d, (d - j.lower) * (j.upper - d)])
            self.slides[j.name] = d
        return self.slides[j.name]

    @staticmethod
    def _axis(prog: Program, j, Rp):
        """The joint axis in world, ``R(q_parent) a``: constants for a fixed parent, else new
        variables ``u = R(q_parent) a`` so that ``d u`` stays bilinear (18a with a slide)."""
        u = Rp @ j.axis
        if all(not hasattr(e, "degree") or e.degree == 0 for e in u):
            return u
        w = prog.new_vars(3, f"u[{j.name}]")
        prog.add_eq(w - u)
        return w

    def _with_target(self, target, rotation, ball: bool) -> Program:
        """A copy of the base program with the target constraints: ``p_link = target`` (and
        ``R(q_link) = rotation``) as equalities, or (``ball``) ``|p_link - target| <= POS_TOL`` and
        ``|R(q_link) - rotation|_F <= ROT_BALL`` (the rotation angle between them ``<= ROT_TOL``)."""
        prog = copy.copy(self.base_program)
        prog.equalities, prog.inequalities, prog.socs = (list(prog.equalities), list(prog.inequalities),
                                                         list(prog.socs))
        q, p = self.pose[self.target_link]
        pos = p - np.asarray(target, float)
        rot = quat_rotation(q).ravel() - np.asarray(rotation, float).ravel() if self.orientation else None
        if ball:
            prog.add_soc([POS_TOL, *pos])
            if rot is not None:
                prog.add_soc([ROT_BALL, *rot])
        else:
            prog.add_eq(pos)
            if rot is not None:
                prog.add_eq(rot)  # R(q_link) = R_target: sign-free, unlike q_link = +-q_target
        return prog

    def _target_rows(self, ball: bool) -> np.ndarray:
        """Rows of the lifted right-hand side holding the target's entries (position, then rotation)."""
        base = self.base_program
        k = 3 + 9 * self.orientation
        if not ball:
            return len(base.equalities) + np.arange(k)
        start = len(base.equalities) + len(base.inequalities) + sum(len(c) for c in base.socs)
        rows = start + 1 + np.arange(3)  # after the radius entry of the position ball
        return np.concatenate([rows, start + 5 + np.arange(9)]) if self.orientation else rows

    def _for_target(self, target, rotation=None, ball: bool = False):
        """``(program, lifted)`` for this target: the right-hand side of the lifting shifted."""
        prog, lifted = (self.ball, self.ball_lifted) if ball else (self.exact, self.lifted)
        if self.target_link is None:
            return prog, lifted
        t = np.asarray(target, float)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise InputError(f"target must be a finite 3-vector (m), got {target!r}")
        values = t
        if self.orientation:
            Rt = np.asarray(rotation, float)
            if Rt.shape != (3, 3) or not np.allclose(Rt @ Rt.T, np.eye(3), atol=1e-9) or np.linalg.det(Rt) < 0:
                raise InputError("rotation must be a 3x3 rotation matrix")
            values = np.concatenate([t, Rt.ravel()])
        b = lifted.b.copy()
        b[self._target_rows(ball)] -= values  # the placeholder target is 0
        return self._with_target(t, rotation, ball), replace(lifted, b=b)

    def angles_of(self, x) -> dict:
        """Joint angles (rad) from a solution vector: ``theta = 2 atan2(s, c)``; slides ``d`` (m);
        mimics from their sources; the joints outside the problem at 0 clipped into their limits."""
        out = {j.name: float(np.clip(0.0, j.lower, j.upper)) for j in self.chain.joints if j.kind != "fixed"}
        for name, cs in self.half.items():
            c, s = cs[0].value(x), cs[1].value(x)
            out[name] = 2.0 * float(np.arctan2(s, c))
        out.update({name: d.value(x) for name, d in self.slides.items()})
        for j in self.chain.joints:
            if j.mimic is not None:
                out[j.name] = self.chain.mimicked(j, out)
        return out

    def base_pose(self, x):
        """``(R, p)`` of the base link in a solution (identity for the root)."""
        q, p = self.pose[self.base_link]
        qv = np.array([e.value(x) if hasattr(e, "value") else float(e) for e in q])
        pv = np.array([e.value(x) if hasattr(e, "value") else float(e) for e in p])
        return quat_rotation(qv / np.linalg.norm(qv)), pv

    def verify(self, angles, target=None, rotation=None, base=None) -> tuple[bool, float, float, str]:
        """Forward kinematics check of ``angles``: ``(ok, position_error, normal_error, why)``;
        ``base = (R, p)`` places a floating base link (poses relative to it are mapped to world)."""
        if not self.chain.within_limits(angles, tol=1e-7):
            return False, np.inf, np.inf, "joint limits violated"
        poses = self.chain.fk(angles)
        if self.floating:
            Rb, pb = base
            R0, p0 = poses[self.base_link]
            Rm = Rb @ R0.T  # world_new = Rm (world_fk - p0) + pb
            poses = {k: (Rm @ R, Rm @ (p - p0) + pb) for k, (R, p) in poses.items()}
        perr = nerr = 0.0
        if self.target_link is not None:
            perr = float(np.linalg.norm(poses[self.target_link][1] - np.asarray(target, float)))
            if self.orientation:
                Rl = poses[self.target_link][0]
                nerr = float(np.arccos(np.clip((np.trace(Rl.T @ np.asarray(rotation, float)) - 1) / 2, -1, 1)))
        for c in self.contacts:
            pe, ne = c.face.errors(*poses[c.face.link], c.point, c.normal)
            perr, nerr = max(perr, pe), max(nerr, ne)
        ok = perr <= POS_TOL and nerr <= ROT_TOL
        return ok, perr, nerr, "" if ok else f"forward kinematics off by {perr:.2e} m / {nerr:.2e} rad"

    def solve(self, target=None, rotation=None, *, max_iter: int = 15, restarts: int = 4, seed: int = 0,
              tol: float = 1e-6) -> IKResult:
        """Algorithm 1, ``max_iter`` iterations per attempt and up to ``restarts`` attempts: the
        first without randomization (``x_prev = x``; measured: converges more often and in fewer
        SDPs here), the others with it (seeds ``seed + 1, ...``). The rank penalty either converges
        within ~5-15 SDPs or stalls, so short attempts beat one long one. The trace
        heuristic is the same SDP in every attempt; its infeasibility ends the search at once.

        With a target, the exact target is tried first; when its relaxation is infeasible (the
        exact target is out of reach), the target relaxed to the tolerance balls decides: its
        infeasibility proves that no posture comes within ``POS_TOL`` m (and ``ROT_TOL`` rad) of
        the target -- ``unreachable`` -- and a posture it finds, verified by forward kinematics to
        the same tolerances, is ``reachable``. So no posture within the tolerances of an
        ``unreachable`` target exists, whichever solver looks for one."""
        start = time.perf_counter()
        bmi, calls, inexact = self._attempts(self._for_target(target, rotation), max_iter, restarts, seed, tol)
        ball = bmi.status == INFEASIBLE and self.ball is not None
        if ball:
            bmi, c2, i2 = self._attempts(self._for_target(target, rotation, ball=True), max_iter, restarts, seed, tol)
            calls, inexact = calls + c2, inexact + i2
        common = dict(sdp_calls=calls, t_history=list(bmi.t_history), inexact_sdp_calls=inexact)
        within = f"within {POS_TOL:g} m" + (f" and {ROT_TOL:g} rad" if self.orientation else "")
        if bmi.status == INFEASIBLE:
            what = f"no posture comes {within} of the target" if ball else "no joint angles satisfy the constraints"
            return IKResult(UNREACHABLE, None, time=time.perf_counter() - start,
                            message=f"{what} (proof). {bmi.message}", **common)
        note = f"the exact target is out of reach (proof); tolerance ball {within}: " if ball else ""
        if bmi.status == NUMERICAL_FAILURE:
            return IKResult(NUMERICAL_FAILURE, None, time=time.perf_counter() - start, message=note + bmi.message,
                            **common)
        if bmi.status != FEASIBLE:
            return IKResult(UNKNOWN, None, time=time.perf_counter() - start, message=note + bmi.message, **common)
        angles = self.angles_of(bmi.x)
        base = self.base_pose(bmi.x) if self.floating else None
        ok, perr, nerr, why = self.verify(angles, target, rotation, base)
        if not ok:
            return IKResult(UNKNOWN, None, time=time.perf_counter() - start,
                            message=f"{note}BMI converged but {why}", position_error=perr, normal_error=nerr, **common)
        return IKResult(REACHABLE, angles, time=time.perf_counter() - start, message=note + bmi.message,
                        position_error=perr, normal_error=nerr, base_pose=base, **common)

    def _attempts(self, program_lifted, max_iter, restarts, seed, tol):
        """``(last BMIResult, SDP calls, inexact SDP calls)`` of up to ``restarts`` attempts."""
        prog, lifted = program_lifted
        calls = inexact = 0
        for k in range(max(1, int(restarts))):
            bmi = solve_bmi(prog, lifted=lifted, max_iter=max_iter, seed=seed + k, tol=tol, feas_tol=tol,
                            accept_inexact=True, randomize=k > 0, x_bound=self.x_bound)
            calls += bmi.sdp_calls
            inexact += bmi.inexact_sdp_calls
            if bmi.status != UNKNOWN:
                break
        return bmi, calls, inexact
