"""Convex shapes by their support functions, and a robot's collision geometry read from its URDF.

A convex set S is known here by its support function ``h_S(a) = max_{x in S} a' x``; that is all a
separating plane needs: the plane ``a' x = b`` (``|a| = 1``) puts S on its negative side when
``h_S(a) <= b`` and on its positive side when ``-h_S(-a) >= b``. Shapes are placed in the world by
``x_world = R x + p`` (metres). A URDF collision mesh stands for its convex hull (a superset, so a
plane that clears the hull clears the mesh).

:func:`urdf_collision_shapes` is this module's own reading of the URDF's ``<collision>`` elements
(boxes, spheres, cylinders, capsules, meshes with their ``scale``): the verifier of a collision
certificate (:mod:`.certificate`) uses it with our forward kinematics, independently of the
pinocchio + coal model that the optimizer uses (:mod:`.model`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..spatial import rpy_matrix

__all__ = ["Shape", "LinkShape", "urdf_collision_shapes", "hull_vertices", "coal_geometry"]

KINDS = ("sphere", "box", "cylinder", "capsule", "hull")


@dataclass(frozen=True)
class Shape:
    """A convex shape: ``kind`` (``sphere``, ``box``, ``cylinder``, ``capsule`` (axes along the local z),
    ``hull``), its placement ``R``, ``p`` and its size: ``radius`` (sphere, cylinder, capsule),
    ``half`` (box half extents, m), ``length`` (cylinder, capsule: along z, the capsule's between its
    sphere centres), ``vertices`` (hull, in the local frame)."""

    kind: str
    R: np.ndarray
    p: np.ndarray
    radius: float = 0.0
    half: np.ndarray | None = None
    length: float = 0.0
    vertices: np.ndarray | None = None

    def placed(self, R, p) -> "Shape":
        """This shape moved by the rigid motion ``x -> R x + p``."""
        R, p = np.asarray(R, float), np.asarray(p, float)
        return replace(self, R=R @ self.R, p=R @ self.p + p)

    def support(self, a) -> np.ndarray:
        """``h(a) = max_{x in shape} a' x`` for directions ``a`` (k, 3) (or one (3,))."""
        a = np.asarray(a, float)
        one = a.ndim == 1
        a = np.atleast_2d(a)
        base = a @ self.p
        local = a @ self.R  # rows: R' a
        if self.kind == "sphere":
            out = base + self.radius * np.linalg.norm(a, axis=1)
        elif self.kind == "box":
            out = base + np.abs(local) @ self.half
        elif self.kind in ("cylinder", "capsule"):
            along = np.abs(local[:, 2]) * self.length / 2
            if self.kind == "capsule":
                out = base + along + self.radius * np.linalg.norm(a, axis=1)
            else:
                out = base + along + self.radius * np.linalg.norm(local[:, :2], axis=1)
        else:
            out = (local @ self.vertices.T).max(axis=1) + base
        return out[0] if one else out

    def ball(self) -> tuple[np.ndarray, float]:
        """A ball ``(centre, radius)`` that holds the shape (world frame)."""
        if self.kind == "sphere":
            return self.p.copy(), self.radius
        if self.kind == "box":
            return self.p.copy(), float(np.linalg.norm(self.half))
        if self.kind in ("cylinder", "capsule"):
            extra = self.radius if self.kind == "capsule" else 0.0
            return self.p.copy(), float(np.hypot(self.length / 2, self.radius) + extra)
        c = self.vertices.mean(axis=0)
        return self.R @ c + self.p, float(np.linalg.norm(self.vertices - c, axis=1).max())

    def world_vertices(self) -> np.ndarray | None:
        """A hull's vertices in the world frame (None for the other kinds)."""
        return None if self.vertices is None else self.vertices @ self.R.T + self.p


@dataclass(frozen=True)
class LinkShape:
    """One collision element of a URDF link: ``link``, ``index`` (its order among the link's
    ``<collision>`` elements) and its :class:`Shape` in the link frame."""

    link: str
    index: int
    shape: Shape

    @property
    def name(self) -> str:
        return f"{self.link}#{self.index}"


def coal_geometry(shape: Shape):
    """The coal shape of ``shape`` in its own frame (placement apart)."""
    import coal

    if shape.kind == "sphere":
        return coal.Sphere(shape.radius)
    if shape.kind == "box":
        return coal.Box(*(2 * shape.half))
    if shape.kind == "cylinder":
        return coal.Cylinder(shape.radius, shape.length)
    if shape.kind == "capsule":
        return coal.Capsule(shape.radius, shape.length)
    points = coal.StdVec_Vec3s()
    for v in shape.vertices:
        points.append(np.asarray(v, float))
    return coal.Convex.convexHull(points, False, "")


def hull_vertices(points) -> np.ndarray:
    """The vertices of the convex hull of ``points`` (n, 3) (qhull); degenerate sets are returned as given."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.asarray(points, float)
    try:
        return pts[ConvexHull(pts).vertices]
    except (QhullError, ValueError):
        return pts


def _floats(text, n, what, default=0.0):
    if not text:
        return np.full(n, default, float)
    try:
        v = np.array([float(x) for x in text.split()])
    except ValueError:
        v = np.zeros(0)
    if v.shape != (n,) or not np.isfinite(v).all():
        raise InputError(f"{what}: expected {n} finite numbers, got {text!r}")
    return v


def _mesh_hull(filename: str, urdf: Path, scale) -> np.ndarray:
    import trimesh

    path = Path(filename[len("file://"):] if filename.startswith("file://") else filename)
    if not path.is_absolute():
        path = urdf.parent / path
    if not path.is_file():
        raise InputError(f"{urdf}: collision mesh {filename!r} not found")
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many kinds for unreadable files
        raise InputError(f"{urdf}: cannot read collision mesh {path.name}: {exc}") from None
    if len(getattr(mesh, "vertices", ())) < 4:
        raise InputError(f"{urdf}: collision mesh {path.name} has no volume")
    return hull_vertices(np.asarray(mesh.vertices, float) * scale)


def _shape(geometry, urdf: Path, what: str) -> Shape | None:
    eye, zero = np.eye(3), np.zeros(3)
    for g in geometry:
        if g.tag == "sphere":
            return Shape("sphere", eye, zero, radius=float(g.get("radius")))
        if g.tag == "box":
            return Shape("box", eye, zero, half=_floats(g.get("size"), 3, f"{what} box size") / 2)
        if g.tag in ("cylinder", "capsule"):
            return Shape(g.tag, eye, zero, radius=float(g.get("radius")), length=float(g.get("length")))
        if g.tag == "mesh":
            scale = _floats(g.get("scale"), 3, f"{what} mesh scale", default=1.0)
            return Shape("hull", eye, zero, vertices=_mesh_hull(g.get("filename", ""), urdf, scale))
    return None


def urdf_collision_shapes(urdf) -> tuple[LinkShape, ...]:
    """Every ``<collision>`` element of the URDF at ``urdf`` as a :class:`LinkShape` (link frame).
    Elements of no known geometry are refused, naming the link."""
    urdf = Path(urdf)
    out = []
    for link in ET.parse(urdf).getroot().findall("link"):
        for k, c in enumerate(link.findall("collision")):
            what = f"{urdf.name}: link {link.get('name')!r} collision {k}"
            o = c.find("origin")
            xyz = _floats(None if o is None else o.get("xyz"), 3, f"{what} origin")
            rpy = _floats(None if o is None else o.get("rpy"), 3, f"{what} origin")
            geometry = c.find("geometry")
            shape = None if geometry is None else _shape(geometry, urdf, what)
            if shape is None:
                raise InputError(f"{what}: no box, sphere, cylinder, capsule or mesh geometry")
            out.append(LinkShape(link.get("name"), k, shape.placed(rpy_matrix(*rpy), xyz)))
    return tuple(out)
