"""The hand alone with a free palm: collision-free hand postures before the arm is asked.

A posture search that starts from a hand BMI's answer (:mod:`.ik`) inherits its palm pose, which the
BMI chooses without the object: often inside it, in a basin a local method cannot leave. Here the
palm's six degrees of freedom become joints of their own -- three slides along the world axes and
three turns about them (``R_palm = Rx(roll) Ry(pitch) Rz(yaw) T``, with a fixed turn ``T`` chosen per
start so that ``|pitch| <= 45 deg``, far from the Euler angles' lock) -- in a URDF composed from the
hand's subtree (:func:`~.compose.compose`). The collision model (:class:`~rexfs.collision.model.
CollisionModel`), the repair (:func:`~rexfs.collision.repair.repair_posture`) and the separating
planes then apply unchanged to the floating hand: fingertips on their contacts (eq. 20-21), every
hand link clear of the object's pieces, the table, the obstacles and the other fingers.

The starts (:func:`palm_starts`) put the palm *outside*: for an approach direction ``d`` (from the
contacts toward the palm), the hand at a pre-shape (each joint at a fraction of its range) is turned
so that its fingertips' centroid-to-palm axis is ``d`` and its fingertips match the contacts best
about that axis (a one-angle Procrustes fit), then moved onto the contacts' centroid. The
directions: from the object's centre through the contacts' centroid, the table's normal, then a
Fibonacci sphere; starts are ranked by how far the fingertips miss
their contacts plus how deep the palm's ball lies inside the object's pieces. What this proves:
nothing when it finds nothing (a local method from sampled starts); a posture it finds is checked
like any other (planes, independent check).
"""

from __future__ import annotations

import hashlib
from functools import cached_property

import numpy as np

from ..io import write_text_atomic
from ..spatial import axis_angle, rpy_matrix
from .chain import load_urdf
from .compose import Part, cache_dir, compose

__all__ = ["FLOAT_JOINTS", "FloatingHand", "palm_starts", "euler_xyz"]

FLOAT_JOINTS = ("float_x", "float_y", "float_z", "float_roll", "float_pitch", "float_yaw")
SLIDE = 5.0           # m: the palm's slides' range, each way
TURN_RPY = ((0.0, 0.0, 0.0), (np.pi / 2, 0.0, 0.0))  # the two fixed turns T (URDF roll-pitch-yaw, rad)
TURNS = tuple(rpy_matrix(*t) for t in TURN_RPY)
PRESHAPES = (0.5, 0.3, 0.7)  # each joint at this fraction of its range, in this order


def _floater_urdf() -> Part:
    """The six-joint floating base (module docstring) as a URDF part, written once to the cache."""
    links = ["float_world", "float_px", "float_py", "float_pz", "float_rx", "float_ry", "float_flange"]
    axes = ["1 0 0", "0 1 0", "0 0 1"] * 2
    limits = [(-SLIDE, SLIDE)] * 3 + [(-2 * np.pi + 0.01, 2 * np.pi - 0.01), (-np.pi / 2 + 0.01, np.pi / 2 - 0.01),
                                      (-2 * np.pi + 0.01, 2 * np.pi - 0.01)]
    body = "".join(f'<link name="{n}"/>' for n in links)
    for k, name in enumerate(FLOAT_JOINTS):
        kind = "prismatic" if k < 3 else "revolute"
        lo, hi = limits[k]
        body += (f'<joint name="{name}" type="{kind}"><parent link="{links[k]}"/><child link="{links[k + 1]}"/>'
                 f'<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="{axes[k]}"/>'
                 f'<limit lower="{lo!r}" upper="{hi!r}" effort="1" velocity="1"/></joint>')
    text = f'<?xml version="1.0"?>\n<robot name="floater">{body}</robot>\n'
    path = cache_dir() / f"floater-{hashlib.sha256(text.encode()).hexdigest()[:12]}.urdf"
    if not path.is_file():
        write_text_atomic(path, text)
    return Part(path)


def euler_xyz(M) -> tuple[float, float, float]:
    """``(roll, pitch, yaw)`` with ``M = Rx(roll) Ry(pitch) Rz(yaw)`` (``|pitch| < pi/2`` assumed)."""
    pitch = float(np.arcsin(np.clip(M[0, 2], -1.0, 1.0)))
    roll = float(np.arctan2(-M[1, 2], M[2, 2]))
    yaw = float(np.arctan2(-M[0, 1], M[0, 0]))
    return roll, pitch, yaw


class FloatingHand:
    """The hand of ``chain`` below ``palm`` on the floating base, once per fixed turn (module
    docstring): :meth:`chain` and :meth:`model` (its :class:`~rexfs.collision.model.CollisionModel`
    in ``scene`` with ``rules``), :meth:`angles` for a palm pose and finger joints, and
    :meth:`palm_pose` back."""

    def __init__(self, chain, palm: str, scene, rules, self_collision: bool = True):
        self.arm_chain, self.palm = chain, palm
        self.scene, self.rules, self.self_collision = scene, rules, self_collision
        self._models = {}

    @cached_property
    def _parts(self):
        return _floater_urdf(), Part(self.arm_chain.urdf, keep_below=self.palm)

    def chain(self, turn: int):
        """The floating hand's :class:`~.chain.Chain` with fixed turn ``TURNS[turn]``."""
        return self.model(turn).chain

    def model(self, turn: int):
        """Its collision model (built on first use)."""
        if turn not in self._models:
            from ..collision.model import CollisionModel
            floater, hand = self._parts
            name = f"{self.arm_chain.name}-floating{turn}"
            path = compose(name, floater, hand, flange="float_flange", mount=(np.zeros(3), TURN_RPY[turn]))
            self._models[turn] = CollisionModel(load_urdf(path), self.scene, self.rules,
                                                self_collision=self.self_collision)
        return self._models[turn]

    def angles(self, R, p, fingers: dict) -> tuple[int, dict]:
        """``(turn, angles)``: the floating joints placing the palm at ``(R, p)`` (world) and the
        ``fingers`` joint values, with the turn that keeps ``|pitch| <= 45 deg``."""
        turn = min(range(len(TURNS)), key=lambda k: abs((R @ TURNS[k].T)[0, 2]))
        roll, pitch, yaw = euler_xyz(R @ TURNS[turn].T)
        return turn, {**dict(zip(FLOAT_JOINTS, (*map(float, p), roll, pitch, yaw))), **fingers}

    def palm_pose(self, turn: int, angles: dict) -> tuple[np.ndarray, np.ndarray]:
        """``(R, p)`` of the palm for floating ``angles``."""
        return self.chain(turn).fk(angles)[self.palm]


def _fibonacci(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5 ** 0.5) * k
    r = np.sqrt(1 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def _unit(v):
    n = float(np.linalg.norm(v))
    return None if n < 1e-9 else np.asarray(v, float) / n


def _turn_onto(a, d) -> np.ndarray:
    """A rotation taking unit ``a`` to unit ``d``."""
    v, c = np.cross(a, d), float(a @ d)
    if np.linalg.norm(v) < 1e-12:
        if c > 0:
            return np.eye(3)
        w = _unit(np.cross(a, [1.0, 0.0, 0.0])) if abs(a[0]) < 0.9 else _unit(np.cross(a, [0.0, 1.0, 0.0]))
        return axis_angle(w, np.pi)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K * ((1 - c) / (v @ v))


def palm_starts(chain, palm: str, tips, points, *, centre=None, up=None, count: int = 24,
                inside=None) -> list[tuple[float, np.ndarray, np.ndarray, dict]]:
    """Starts ``(score, R, p, fingers)`` for the palm (world pose) and the finger joints (module
    docstring), best first: contact ``i`` (world ``points[i]``) on the fingertip ``tips[i]`` (a
    :class:`~.ik.FingerSphere` or :class:`~.ik.FingerFace`); ``centre`` the object's centre, ``up``
    the table normal; ``count`` approach directions in all; ``inside(x, r) -> depth`` (m) how deep a
    ball of radius ``r`` at ``x`` lies in the object (0 outside)."""
    hand = [j for j in chain.joints if j.kind != "fixed" and palm in {k.parent for k in chain.path_to(j.child)}]
    X = np.asarray(points, float)
    cX = X.mean(0)
    dirs = [d for d in [None if centre is None else _unit(cX - np.asarray(centre, float)), up] if d is not None]
    dirs += list(_fibonacci(max(count - len(dirs), 0)))
    out = []
    for f in PRESHAPES:
        fingers = {j.name: j.lower + f * (j.upper - j.lower) for j in hand if j.mimic is None}
        poses = chain.fk(fingers)
        Rp, pp = poses[palm]
        T = np.array([Rp.T @ (poses[f.link][0] @ _centre(f) + poses[f.link][1] - pp)
                      for f in tips])  # the assigned fingertips in the palm frame
        cT = T.mean(0)
        a = _unit(-cT)  # from the fingertips' centroid to the palm origin, palm frame
        if a is None:
            continue
        for d in dirs:
            d = _unit(d)
            R1 = _turn_onto(a, d)
            Y, Z = (T - cT) @ R1.T, X - cX  # about d: the angle that best matches Y to Z
            Yp, Zp = Y - np.outer(Y @ d, d), Z - np.outer(Z @ d, d)
            s = float(np.sum(np.cross(Yp, Zp) @ d))
            c = float(np.sum(Yp * Zp))
            R = axis_angle(d, float(np.arctan2(s, c))) @ R1
            p = cX - R @ cT
            miss = float(np.sqrt(np.mean(np.sum((T @ R.T + p - X) ** 2, axis=1))))
            depth = 0.0 if inside is None else inside(p, 0.5 * float(np.linalg.norm(cT)))
            out.append((miss + depth, R, p, fingers))
    out.sort(key=lambda s: s[0])
    return out


def _centre(face):
    return face.centre if hasattr(face, "centre") else face.vertices.mean(0)
