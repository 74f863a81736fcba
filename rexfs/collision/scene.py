"""What the robot must not enter: the object (its convex pieces, :mod:`.decompose`, placed in the
world), a table (a half-space) and declared obstacles, and the rules that say how close each link
may come (:class:`Rules`).

Frames: everything here is in the robot's base frame (world), metres. The table is the half-space
``normal' x <= height`` (``normal`` unit, pointing up out of the table).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .shapes import Shape

__all__ = ["Table", "Scene", "Rules", "TIP_DEPTH", "CLEARANCE", "mounted_links", "tip_links"]

TIP_DEPTH = 0.002  # m: how far a fingertip may press into the object's pieces at its contact
CLEARANCE = 0.001  # m: every other link's least distance to the object's pieces, the table and obstacles


@dataclass(frozen=True)
class Table:
    """The half-space ``normal' x <= height`` (world frame; ``normal`` unit, up)."""

    normal: np.ndarray
    height: float

    def gap(self, shape: Shape) -> float:
        """How far ``shape`` stays above the table top (m; negative: inside the table)."""
        return float(-shape.support(-self.normal) - self.height)

    def to_dict(self) -> dict:
        return {"normal": [float(v) for v in self.normal], "height": float(self.height)}


@dataclass(frozen=True)
class Rules:
    """How close the robot may come to its scene: ``clearance`` (m) for every link against the
    object's pieces, the obstacles and the table; the collision elements of a fingertip (the ``tips``
    links; a tip without geometry of its own: the links fixed to it, :func:`tip_links`; with
    ``tip_body``, every link fixed to a tip, the distal phalanx too) may instead press up to
    ``tip_depth`` (m) into the object's pieces, since they touch it.
    The links mounted on the table (:func:`mounted_links`) are never checked against it."""

    clearance: float = CLEARANCE
    tip_depth: float = TIP_DEPTH
    tips: tuple = ()
    tip_body: bool = False

    def to_dict(self) -> dict:
        return {"clearance": self.clearance, "tip_depth": self.tip_depth, "tips": list(self.tips),
                "tip_body": self.tip_body}


@dataclass(frozen=True)
class Scene:
    """The object's convex pieces (hull :class:`Shape` s, world frame), the optional table, the
    obstacles (convex :class:`Shape` s, world frame) and the object's real mesh (world frame, a
    trimesh; for the independent check, :mod:`.check`)."""

    pieces: tuple
    table: Table | None = None
    obstacles: tuple = ()
    mesh: object = None

    @property
    def bodies(self) -> tuple:
        """``[(name, shape)]``: every convex body of the scene (pieces first, then obstacles)."""
        return tuple([(f"piece{i}", s) for i, s in enumerate(self.pieces)] +
                     [(f"obstacle{i}", s) for i, s in enumerate(self.obstacles)])

    @classmethod
    def from_pieces(cls, pieces, rotation, position, **kw) -> "Scene":
        """A scene from pieces given as vertex arrays in the object frame, placed by ``x -> R x + p``."""
        R, p = np.asarray(rotation, float), np.asarray(position, float)
        shapes = tuple(Shape("hull", np.eye(3), np.zeros(3), vertices=np.asarray(v, float)).placed(R, p)
                       for v in pieces)
        return cls(shapes, **kw)


def mounted_links(chain) -> tuple:
    """The links of the root's rigid body and of the body one joint above it: an arm's base and the
    link that turns on it stand on the table and are never checked against it."""
    body = chain.rigid_bodies()
    first = {body[j.child] for j in chain.joints if j.kind != "fixed" and body[j.parent] == chain.root}
    return tuple(sorted(link for link, b in body.items() if b == chain.root or b in first))


def tip_links(chain, tips, with_geometry, rigid_body: bool = False) -> tuple:
    """The links whose collision elements touch the object at a contact: each fingertip link of
    ``tips`` that has collision geometry (``with_geometry``: the links that have), else -- a tip
    that is a bare frame, e.g. a point on the distal phalanx -- the links rigidly fixed to it that
    have; with ``rigid_body``, every link fixed to a tip (:attr:`Rules.tip_body`). The Allegro's tip
    spheres are links of their own: its distal phalanges are not tips and keep the clearance (while
    the whole rigid body counted, they sat 1.8 mm inside the pieces 15 mm from the contact, and
    MuJoCo's hand pressed there)."""
    body, have = chain.rigid_bodies(), set(with_geometry)
    out = set()
    for t in tips:
        fixed = {link for link, b in body.items() if b == body[t] and link in have}
        out |= fixed if rigid_body or t not in have else {t}
    return tuple(sorted(out))
