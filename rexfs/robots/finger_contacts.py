"""The fingertip shapes that touch an object, and their contact constraints (eq. 20-21 of
Dai-Majumdar-Tedrake): a planar face (:class:`FingerFace`) or a sphere (:class:`FingerSphere`) on a link,
placed against an object point with its outward normal (:class:`Contact`). :mod:`rexfs.robots.ik` adds
them to its BMI and checks them on the found posture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..bmi import Program
from ..errors import InputError

__all__ = ["FingerFace", "FingerSphere", "Contact", "distance_to_polygon"]


@dataclass(frozen=True)
class FingerFace:
    """A planar contact polygon on ``link``: ``vertices`` ``(k, 3)`` in the link frame (m), ``normal``
    the unit outward normal of the face (pointing from the finger toward what it touches). One
    vertex is a contact point with its normal (a point on a distal link, named in a config)."""

    link: str
    vertices: np.ndarray
    normal: np.ndarray

    def __post_init__(self):
        V = np.asarray(self.vertices, float)
        n = np.asarray(self.normal, float)
        if V.ndim != 2 or V.shape[1] != 3 or len(V) == 2 or len(V) < 1 or not np.all(np.isfinite(V)):
            raise InputError(f"finger face on {self.link!r}: vertices must be a finite (1, 3) or (k >= 3, 3) array")
        if n.shape != (3,) or not np.isfinite(n).all() or np.linalg.norm(n) < 1e-9:
            raise InputError(f"finger face on {self.link!r}: normal must be a non-zero 3-vector")
        n = n / np.linalg.norm(n)
        if np.abs((V - V.mean(0)) @ n).max() > 1e-9:
            raise InputError(f"finger face on {self.link!r}: vertices are not in the plane normal to the normal")
        object.__setattr__(self, "vertices", V)
        object.__setattr__(self, "normal", n)

    def constrain(self, prog: Program, R, p, point, normal) -> None:
        """(20)-(21): ``v_k^w = p + R v_k``, ``sum alpha_k v_k^w = point``, ``sum alpha_k = 1``,
        ``alpha >= 0``, ``R n + normal = 0`` (``R``, ``p`` the link's pose expressions)."""
        alpha = prog.new_vars(len(self.vertices), f"alpha[{self.link}]")
        vw = [prog.new_vars(3, f"v[{self.link}]") for _ in self.vertices]
        for vk, vl in zip(vw, self.vertices):
            prog.add_eq(vk - p - R @ vl)  # (20a)
        prog.add_eq(np.array([sum(a * vk[d] for a, vk in zip(alpha, vw)) - float(point[d]) for d in range(3)],
                             dtype=object))  # (20b)
        prog.add_eq(sum(alpha) - 1.0)
        prog.add_ineq(list(alpha))
        prog.add_eq(R @ self.normal + np.asarray(normal, float))  # (21)

    def errors(self, R, p, point, normal) -> tuple[float, float]:
        """``(distance of point from the placed face (m), angle between R n and -normal (rad))``."""
        n = R @ self.normal
        nerr = float(np.arccos(np.clip(-n @ np.asarray(normal, float), -1, 1)))
        return distance_to_polygon(np.asarray(point, float), (R @ self.vertices.T).T + p), nerr


@dataclass(frozen=True)
class FingerSphere:
    """A spherical fingertip on ``link``: ``centre`` (link frame, m) and ``radius`` (m), as the
    Allegro hand's collision spheres. It touches an object point ``x`` with outward normal ``c``
    at the sphere point whose outward normal is ``-c``, so the centre sits at ``x + radius c``
    (eq. 20 for a sphere: one linear equation in the link pose; eq. 21 holds by construction)."""

    link: str
    centre: np.ndarray
    radius: float

    def __post_init__(self):
        c = np.asarray(self.centre, float)
        if c.shape != (3,) or not np.isfinite(c).all() or not (np.isfinite(self.radius) and self.radius >= 0):
            raise InputError(f"fingertip sphere on {self.link!r}: a finite centre and a radius >= 0 (m)")
        object.__setattr__(self, "centre", c)
        object.__setattr__(self, "radius", float(self.radius))

    @property
    def vertices(self) -> np.ndarray:
        """The centre as a one-vertex outline (what the pictures mark)."""
        return self.centre[None, :]

    def constrain(self, prog: Program, R, p, point, normal) -> None:
        """``p + R centre = point + radius normal``."""
        prog.add_eq(p + R @ self.centre - (np.asarray(point, float) + self.radius * np.asarray(normal, float)))

    def errors(self, R, p, point, normal) -> tuple[float, float]:
        """``(distance of the touching sphere point from point (m), 0)``: the sphere's normal at
        that point is ``-normal`` exactly."""
        touch = R @ self.centre + p - self.radius * np.asarray(normal, float)
        return float(np.linalg.norm(touch - np.asarray(point, float))), 0.0


@dataclass(frozen=True)
class Contact:
    """Fingertip ``face`` (a :class:`FingerFace` or :class:`FingerSphere`) touches object point
    ``point`` (world, m) whose outward unit normal is ``normal``."""

    face: FingerFace | FingerSphere
    point: np.ndarray
    normal: np.ndarray


def distance_to_polygon(x, V) -> float:
    """Distance from ``x`` to the convex planar polygon with vertices ``V`` (ordered or not)."""
    c = V.mean(0)
    if len(V) == 1:
        return float(np.linalg.norm(x - c))
    n = np.cross(V[1] - V[0], V[2] - V[0])
    n /= np.linalg.norm(n)
    # order the vertices around the centre
    u = V[0] - c
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    order = np.argsort(np.arctan2((V - c) @ w, (V - c) @ u))
    W = V[order]
    y = x - ((x - c) @ n) * n  # projection onto the plane
    inside = all(np.cross(W[(k + 1) % len(W)] - W[k], y - W[k]) @ n >= -1e-12 for k in range(len(W)))
    d_plane = abs((x - c) @ n)
    if inside:
        return float(d_plane)
    best = np.inf
    for k in range(len(W)):
        a, b = W[k], W[(k + 1) % len(W)]
        t = np.clip((x - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(x - (a + t * (b - a)))))
    return best
