"""Collision avoidance of the reach job (``[collision]``, on by default; the config:
:mod:`rexfs.config.reach`): every posture the IK BMI answers ``reachable`` must keep its links out of
the table, the obstacles and each other, as a grasp's postures do (:mod:`.clearance`).

:class:`ReachGuard` builds the scene (no object: the table half-space and the obstacles' convex
pieces, robot base frame) and the pinocchio + coal collision model once per run; per reachable
target, :meth:`ReachGuard.check` runs :meth:`.clearance.CollisionGuard.accept` on the BMI's posture
with one "contact": a zero-radius :class:`~.finger_contacts.FingerSphere` at the palm link's origin
held on the target. That is the least-squares repair that keeps the palm centre on the target while
every pair keeps its gap (:func:`~rexfs.collision.repair.repair_posture`), the separating planes of
the repaired posture and their verification (:mod:`rexfs.collision.certificate`) and the independent
check (:func:`~rexfs.collision.check.check_collisions`). The repaired posture is checked by forward
kinematics to the IK's tolerances (:meth:`.ik.IKProblem.verify`). When the repair finds nothing near
the BMI's posture (on the UR5, a posture folding the wrist into the forearm is too deep for it), it
starts again from least-squares IK postures (``[collision] starts``): on 30 random targets of the UR5
(``tool0``) above a table at its base, all reachable by the BMI, 23 were repaired from the BMI's
posture and the other 7 from at most 4 least-squares starts.

What the answers mean with it on:

* ``reachable``: a posture within the joint limits that puts the palm centre within ``POS_TOL`` of
  the target *and* clears the scene and the robot, with its certificate;
* ``unreachable``: the BMI's proof stands. Collision constraints only shrink the feasible set, so a
  target no posture reaches is reached by no collision-free posture either;
* ``unknown``: the BMI found a posture but the repair found no collision-free one near it, nor near
  the least-squares postures. The repair is a local method: this proves nothing about the other
  postures.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .finger_contacts import Contact, FingerSphere

__all__ = ["OFF_MESSAGE", "ReachGuard", "collision_block"]

OFF_MESSAGE = ("collision avoidance is off ([collision] enabled = false): links may enter the table, the obstacles "
               "and each other")


def _scene(options):
    """``(Scene, summary)``: the table and the obstacles of a reach config's ``[scene]`` (no object)."""
    from ..collision import Scene, Table
    from .clearance import _obstacle

    sc = options.scene
    table = None if sc.table_height is None else Table(np.asarray(sc.table_normal) / np.linalg.norm(sc.table_normal),
                                                       float(sc.table_height))
    obstacles = tuple(s for o in sc.obstacles for s in _obstacle(o, options.base_dir))
    return Scene((), table=table, obstacles=obstacles), {"table": None if table is None else table.to_dict(),
                                                         "obstacles": len(obstacles)}


class ReachGuard:
    """The collision side of one reach run: the scene and the collision model, built once
    (:class:`.clearance.CollisionGuard` without an object), and :meth:`check` per reachable posture."""

    def __init__(self, chain, palm: str, options):
        from ..collision import Rules
        from .clearance import CollisionGuard

        c = options.collision
        self.chain, self.palm, self.starts = chain, palm, c.starts
        self.scene, info = _scene(options)
        self.rules = Rules(c.clearance, 0.0, ())  # no fingertip touches anything: every link keeps the clearance
        self.guard = CollisionGuard(chain, self.scene, self.rules, c.self_collision)
        self.block = {"enabled": True, "rules": {"clearance": c.clearance}, "self_collision": c.self_collision,
                      "starts": c.starts,
                      "self_excluded": [list(pair) for pair in self.guard.model.excluded], "scene": info,
                      "elements": len(self.guard.shapes), "pairs": len(self.guard.model.pairs),
                      "message": "every reachable posture clears the table, the obstacles and the robot itself"}

    def _attempt(self, angles: dict, target, verify) -> tuple[dict | None, dict]:
        """One repair from ``angles`` (:meth:`check`'s steps), ``(angles or None, block)``."""
        palm = Contact(FingerSphere(self.palm, np.zeros(3), 0.0), np.asarray(target, float), np.array([0.0, 0, 1]))
        full, block = self.guard.accept(angles, [palm])
        if not np.isfinite(block["repair"]["min_gap"]):  # no pair to keep apart (no table, obstacle or self pair)
            block["repair"]["min_gap"] = None
        if full is None:
            return None, block
        repaired = {n: float(full.get(n, v)) for n, v in angles.items()}
        ok, perr, _, why = verify(repaired, target)
        block["position_error"] = perr
        if not ok:
            return None, {**block, "reason": f"the repaired posture fails forward kinematics: {why}"}
        return repaired, block

    def check(self, angles: dict, target, verify, seed: int = 0) -> tuple[dict | None, dict]:
        """``(angles or None, block)``: a posture with the palm centre on ``target`` that clears the scene
        (every joint of ``angles``), or None, and the answer's ``collision`` block.

        The repair starts from the BMI's posture ``angles``; when it finds none there, from the
        least-squares IK postures of up to ``starts`` random starts (:func:`.nonlinear_ik.nonlinear_ik`,
        one start each, seeds ``seed * starts + k``; the joints off the palm's path keep their values in
        ``angles``). The block is :meth:`.clearance.CollisionGuard.accept`'s for the posture kept (or
        the BMI's, on failure: ``reason``), plus ``position_error``, ``start`` ("bmi" or "least squares
        k"), ``bmi_joint_angles`` and ``attempts`` (the reason of each start that failed).
        ``verify``: :meth:`.ik.IKProblem.verify` of the run's IK problem."""
        from .nonlinear_ik import nonlinear_ik

        found, block = self._attempt(angles, target, verify)
        first, attempts, start = block, [], "bmi"
        for k in range(self.starts if found is None else 0):
            attempts.append({"start": start, "reason": block["reason"]})
            start = f"least squares {k}"
            path, _, _ = nonlinear_ik(self.chain, self.palm, target, starts=1, seed=seed * self.starts + k)
            if path is None:
                block = {"reason": "least-squares IK missed the target"}
                continue
            found, block = self._attempt({**angles, **path}, target, verify)
            if found is not None:
                break
        if found is None:
            attempts.append({"start": start, "reason": block["reason"]})
            block = first
            if attempts[1:]:
                block["reason"] = (f"{first['reason']}; nor from {len(attempts) - 1} least-squares IK postures")
        return found, {**block, "start": start if found is not None else None, "bmi_joint_angles": dict(angles),
                       "attempts": attempts}


def collision_block(chain, palm: str, options) -> tuple[ReachGuard | None, dict]:
    """``(guard or None, block)``: the run's :class:`ReachGuard` (None when off, or when the URDF has no
    collision geometry) and the ``collision`` block at the top of ``result.json``."""
    from importlib.util import find_spec

    from ..collision import urdf_collision_shapes

    if not options.collision.enabled:
        return None, {"enabled": False, "message": OFF_MESSAGE}
    if not urdf_collision_shapes(chain.urdf):
        return None, {"enabled": True, "elements": 0,
                      "message": "the URDF has no collision geometry: nothing to check (links may enter the table, "
                                 "the obstacles and each other)"}
    if find_spec("pinocchio") is None or find_spec("coal") is None:
        raise InputError("collision avoidance needs pinocchio and coal: pip install 'rexfs[robots]', or set "
                         "[collision] enabled = false", field="collision.enabled")
    guard = ReachGuard(chain, palm, options)
    return guard, guard.block
