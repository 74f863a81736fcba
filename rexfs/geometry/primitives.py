"""Analytic 3D objects, all centred at the origin: ``Box``, ``Prism``, ``Cylinder``, ``Sphere``,
``Ellipsoid``.

Conventions
-----------
* Lengths in the user's unit, ``measure`` = volume (unit³). The prism / cylinder axis is z.
* Normals are exact analytic **outward** unit normals (ellipsoid: normalised gradient of
  x²/a² + y²/b² + z²/c²).
* Labels (face ids): prism: side face ``e`` (over outline edge ``e``) = ``e``, top (+z) = k,
  bottom (-z) = k + 1; box: as the prism over the rectangle (-a,-b), (a,-b), (a,b), (-a,b), i.e.
  0: -y, 1: +x, 2: +y, 3: -x, 4: +z, 5: -z; cylinder: side 0, top 1, bottom 2; sphere, ellipsoid: 0.
* ``gamma`` (the REFS paper's γ): polyhedra: distance from the centroid to the closest face; curved
  shapes: minimum distance from the centroid to the surface.

Sampling methods (keys of the sampling spec)
--------------------------------------------
* ``uniform`` (``count``, ``seed`` = 0, ``margin`` = 0; no ``margin`` for sphere / ellipsoid):
  exactly ``count`` points uniform by area over the surface (area-weighted face choice, then uniform
  in the face), rejecting points closer than ``margin`` to a face edge (cylinder: to the rims),
  with ``numpy.random.default_rng(seed)``: deterministic per seed.
* ``grid`` (box, prism): cell centres. Each side face is cut into ``cells = [along, across]``
  rectangles (along the edge x along z). Prism caps: the centres of a square grid of pitch
  ``cap_pitch`` (default: first side face's along-pitch L0 / along) anchored at the first outline
  vertex and aligned with the first edge, kept if strictly inside the polygon. Box: ``cells`` is
  ``[along, across]`` (= ``[nx, ny, nz]`` with nx = ny = along, nz = across) or ``[nx, ny, nz]``
  cells per axis; every face, caps included, is an nx·ny / nx·nz / ny·nz grid.
  Order: side faces in edge order, then top, then bottom; inside a face along index outer,
  across index inner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np
import trimesh

from ..problem.candidates import Candidates
from ..errors import InputError
from ..validate import check_candidate_count
from .outline import (Outline, _cross, _freeze_mapping, distance_to_segments, ear_clip, grid_in_polygon,
                      merge_defaults, read_spec, spec_cells, spec_count, spec_float, spec_int)

_UNIFORM_MARGIN = frozenset({"count", "seed", "margin"})
_UNIFORM = frozenset({"count", "seed"})
_DEFAULT_UNIFORM = {"method": "uniform", "count": 200, "seed": 0}


def positive_size(value, n: int | None, *, source: str, field: str) -> np.ndarray | float:
    """A positive finite number (``n`` is None) or a list of ``n`` of them; else InputError."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is None or (n is None and a.ndim != 0) or (n is not None and a.shape != (n,)) or \
            isinstance(value, bool) or (n is not None and any(isinstance(x, bool) for x in value)):
        want = "a number" if n is None else f"a list of {n} numbers"
        raise InputError(f"must be {want}, got {value!r}", source=source, field=field)
    if not np.isfinite(a).all() or (a <= 0).any():
        raise InputError(f"must be positive and finite, got {value!r}", source=source, field=field)
    if n is None:
        return float(a)
    a.setflags(write=False)
    return a


def uniform_rejection(draw: Callable, count: int, seed: int, *, source: str):
    """Call ``draw(rng, k) -> (points, normals, labels, ok)`` until ``count`` accepted samples.

    Returns the first ``count`` accepted rows, in draw order (deterministic per ``seed``).
    """
    rng = np.random.default_rng(seed)
    parts, got, drawn, batch = [], 0, 0, max(64, int(1.25 * count) + 16)
    while got < count:
        p, n, lab, ok = draw(rng, batch)
        parts.append((p[ok], n[ok], lab[ok]))
        got += int(ok.sum())
        drawn += batch
        if got < count:
            rate = got / drawn
            if drawn > 200_000 and rate < 1e-3:
                raise InputError("margin leaves (almost) no surface to sample", source=source, field="sampling.margin")
            batch = int(min(2_000_000, 1.25 * (count - got) / max(rate, 1e-3) + 16))
    p, n, lab = (np.concatenate(x)[:count] for x in zip(*parts))
    return p, n, lab


def _spec_uniform(spec, source):
    return spec_count(spec, source=source), spec_int(spec, "seed", source=source, default=0, minimum=0), \
        spec_float(spec, "margin", source=source, default=0.0)


def _lift(p2: np.ndarray, z: float) -> np.ndarray:
    return np.column_stack([p2, np.full(len(p2), z)])


# --------------------------------------------------------------------------------------------
# Prism and Box
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Prism:
    """Right prism over a ccw ``outline``, axis z, z in [-height/2, height/2].

    Centroid = (outline centroid, 0): the origin for a centred outline (the default of
    :class:`Outline`). Faces: one side face per outline edge, then top (+z), bottom (-z).
    """

    outline: Outline
    height: float
    default_sampling: Mapping | None = field(default=None, repr=False)
    source: str = field(default="prism", repr=False)

    dim = 3
    polyhedral = True  # its pieces' normals are the surface's (rexfs.problem.margins, position tolerance)
    DEFAULT_SAMPLING = {"method": "grid", "cells": [10, 5]}
    METHODS = {"grid": frozenset({"cells", "cap_pitch"}), "uniform": _UNIFORM_MARGIN}

    def __post_init__(self):
        if not isinstance(self.outline, Outline):
            raise InputError("a prism needs an Outline", source=self.source, field="object.vertices")
        object.__setattr__(self, "height", positive_size(self.height, None, source=self.source, field="object.height"))
        object.__setattr__(self, "default_sampling",
                           _freeze_mapping(self.DEFAULT_SAMPLING if self.default_sampling is None else self.default_sampling))

    @property
    def measure(self) -> float:
        """Volume = outline area x height."""
        return self.outline.measure * self.height

    @property
    def centroid(self) -> np.ndarray:
        return np.append(self.outline.centroid, 0.0)

    @property
    def gamma(self) -> float:
        """Distance from the centroid to the closest face: min(h/2, distance to the side faces)."""
        v = self.outline.vertices
        d = distance_to_segments(self.outline.centroid[None], v, np.roll(v, -1, axis=0))[0]
        return float(min(self.height / 2, d))

    @property
    def n_faces(self) -> int:
        return len(self.outline.vertices) + 2

    def to_trimesh(self) -> trimesh.Trimesh:
        v = self.outline.vertices
        k, h = len(v), self.height / 2
        verts = np.vstack([_lift(v, -h), _lift(v, h)])
        e = np.arange(k)
        f = (e + 1) % k
        sides = np.vstack([np.column_stack([e, f, f + k]), np.column_stack([e, f + k, e + k])])
        tri = ear_clip(v)
        faces = np.vstack([sides, tri + k, tri[:, ::-1]])
        return trimesh.Trimesh(verts, faces, process=False)

    # --- sampling -----------------------------------------------------------------------------
    def _grid(self, along: np.ndarray, across: np.ndarray, cap: np.ndarray, mu, source: str) -> Candidates:
        """Side face e: along[e] x across[e] cell centres; caps: points ``cap`` (m, 2)."""
        o, h, k = self.outline, self.height, len(self.outline.vertices)
        pts, nrm, lab = [], [], []
        for e in range(k):
            s = (np.arange(along[e]) + 0.5) / along[e]
            z = (np.arange(across[e]) + 0.5) / across[e] * h - h / 2
            ss, zz = np.meshgrid(s, z, indexing="ij")  # along outer, across inner
            xy = o.vertices[e] + ss.ravel()[:, None] * o.edge_vectors[e]
            pts.append(np.column_stack([xy, zz.ravel()]))
            nrm.append(np.tile(np.append(o.edge_normals[e], 0.0), (len(xy), 1)))
            lab.append(np.full(len(xy), e))
        for z, label in ((h / 2, k), (-h / 2, k + 1)):
            pts.append(_lift(cap, z))
            nrm.append(np.tile([0.0, 0.0, np.sign(z)], (len(cap), 1)))
            lab.append(np.full(len(cap), label))
        return Candidates(np.vstack(pts), np.vstack(nrm), mu, np.concatenate(lab), source=source, orientation="outward")

    def _draw_uniform(self, margin: float):
        o, h, k = self.outline, self.height, len(self.outline.vertices)
        v = o.vertices
        tri = ear_clip(v)
        ta, tb, tc = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
        tri_area = 0.5 * np.abs(_cross(tb - ta, tc - ta))
        area = np.concatenate([o.edge_lengths * h, [o.measure, o.measure]])
        p_face = area / area.sum()
        L = o.edge_lengths

        def draw(rng, m):
            face = rng.choice(k + 2, size=m, p=p_face)
            u1, u2 = rng.random(m), rng.random(m)
            pts, nrm, ok = np.empty((m, 3)), np.zeros((m, 3)), np.ones(m, bool)
            side = face < k
            e = face[side]
            pts[side, :2] = v[e] + u1[side, None] * o.edge_vectors[e]
            pts[side, 2] = (u2[side] - 0.5) * h
            nrm[side, :2] = o.edge_normals[e]
            s = u1[side] * L[e]
            ok[side] = (s >= margin) & (s <= L[e] - margin) & (np.abs(pts[side, 2]) <= h / 2 - margin)
            cap = ~side
            t = rng.choice(len(tri), size=int(cap.sum()), p=tri_area / tri_area.sum())
            a, b = u1[cap], u2[cap]
            flip = a + b > 1
            a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
            xy = ta[t] + a[:, None] * (tb[t] - ta[t]) + b[:, None] * (tc[t] - ta[t])
            top = face[cap] == k
            pts[cap, :2] = xy
            pts[cap, 2] = np.where(top, h / 2, -h / 2)
            nrm[cap, 2] = np.where(top, 1.0, -1.0)
            if margin > 0 and len(xy):
                ok[cap] = distance_to_segments(xy, v, np.roll(v, -1, axis=0)) >= margin
            return pts, nrm, face, ok

        return draw

    def candidates(self, sampling: Mapping | None, mu: float, *, source: str = "prism") -> Candidates:
        """Grid or uniform candidates (see the module docstring)."""
        spec = merge_defaults(self.default_sampling, sampling)
        method = read_spec(spec, self.METHODS, source=source, what="prism")
        if method == "grid":
            along, across = spec_cells(spec, source=source, default=None)
            pitch = spec_float(spec, "cap_pitch", source=source, default=self.outline.edge_lengths[0] / along,
                               positive=True)
            check_candidate_count(2 * self.outline.measure / pitch ** 2, source=source, field="sampling.cap_pitch")
            k = len(self.outline.vertices)
            cap = grid_in_polygon(self.outline.vertices, pitch)
            return self._grid(np.full(k, along), np.full(k, across), cap, mu, source)
        count, seed, margin = _spec_uniform(spec, source)
        if 2 * margin >= min(self.height, self.outline.edge_lengths.min()):
            raise InputError("margin leaves nothing of a side face", source=source, field="sampling.margin")
        p, n, lab = uniform_rejection(self._draw_uniform(margin), count, seed, source=source)
        return Candidates(p, n, mu, lab, source=source, orientation="outward")


@dataclass(frozen=True, eq=False)
class Box:
    """Axis-aligned box centred at the origin; ``extents`` = full side lengths (x, y, z).

    Behaves as the prism over the rectangle (-a,-b), (a,-b), (a,b), (-a,b) with a, b = half
    extents (face labels 0: -y, 1: +x, 2: +y, 3: -x, 4: +z, 5: -z).
    """

    extents: np.ndarray
    default_sampling: Mapping | None = field(default=None, repr=False)
    source: str = field(default="box", repr=False)
    prism: Prism = field(init=False, repr=False)

    dim = 3
    polyhedral = True  # its pieces' normals are the surface's (rexfs.problem.margins, position tolerance)
    DEFAULT_SAMPLING = {"method": "grid", "cells": [5, 5, 5]}
    METHODS = {"grid": frozenset({"cells"}), "uniform": _UNIFORM_MARGIN}

    def __post_init__(self):
        ext = positive_size(self.extents, 3, source=self.source, field="object.extents")
        a, b, c = ext / 2
        rect = Outline([[-a, -b], [a, -b], [a, b], [-a, b]], centre=False, source=self.source)
        object.__setattr__(self, "extents", ext)
        object.__setattr__(self, "prism", Prism(rect, c * 2, source=self.source))
        object.__setattr__(self, "default_sampling",
                           _freeze_mapping(self.DEFAULT_SAMPLING if self.default_sampling is None else self.default_sampling))

    @property
    def measure(self) -> float:
        return float(np.prod(self.extents))

    @property
    def centroid(self) -> np.ndarray:
        return np.zeros(3)

    @property
    def gamma(self) -> float:
        return float(self.extents.min() / 2)

    def to_trimesh(self) -> trimesh.Trimesh:
        return trimesh.creation.box(extents=self.extents)

    def candidates(self, sampling: Mapping | None, mu: float, *, source: str = "box") -> Candidates:
        spec = merge_defaults(self.default_sampling, sampling)
        method = read_spec(spec, self.METHODS, source=source, what="box")
        if method == "uniform":
            return self.prism.candidates(spec, mu, source=source)
        cells = spec_cells(spec, source=source, default=None, lengths=(2, 3))
        nx, ny, nz = (cells[0], cells[0], cells[1]) if len(cells) == 2 else cells
        a, b = self.extents[:2] / 2
        gx = (np.arange(nx) + 0.5) / nx * 2 * a - a
        gy = (np.arange(ny) + 0.5) / ny * 2 * b - b
        cap = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
        return self.prism._grid(np.array([nx, ny, nx, ny]), np.full(4, nz), cap, mu, source)


# --------------------------------------------------------------------------------------------
# curved shapes
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Cylinder:
    """Solid circular cylinder, axis z, z in [-height/2, height/2]; labels side 0, top 1, bottom 2."""

    radius: float
    height: float
    default_sampling: Mapping | None = field(default=None, repr=False)
    source: str = field(default="cylinder", repr=False)

    dim = 3
    DEFAULT_SAMPLING = _DEFAULT_UNIFORM
    METHODS = {"uniform": _UNIFORM_MARGIN}

    def __post_init__(self):
        object.__setattr__(self, "radius", positive_size(self.radius, None, source=self.source, field="object.radius"))
        object.__setattr__(self, "height", positive_size(self.height, None, source=self.source, field="object.height"))
        object.__setattr__(self, "default_sampling",
                           _freeze_mapping(self.DEFAULT_SAMPLING if self.default_sampling is None else self.default_sampling))

    @property
    def measure(self) -> float:
        return math.pi * self.radius ** 2 * self.height

    @property
    def centroid(self) -> np.ndarray:
        return np.zeros(3)

    @property
    def gamma(self) -> float:
        return float(min(self.radius, self.height / 2))

    def to_trimesh(self, sections: int = 64) -> trimesh.Trimesh:
        return trimesh.creation.cylinder(radius=self.radius, height=self.height, sections=sections)

    def candidates(self, sampling: Mapping | None, mu: float, *, source: str = "cylinder") -> Candidates:
        """Uniform by area; ``margin`` kept from both rims on the side and on the caps."""
        spec = merge_defaults(self.default_sampling, sampling)
        read_spec(spec, self.METHODS, source=source, what="cylinder")
        count, seed, margin = _spec_uniform(spec, source)
        r, h = self.radius, self.height
        if margin >= r or 2 * margin >= h:
            raise InputError("margin leaves nothing of the surface", source=source, field="sampling.margin")
        area = np.array([2 * math.pi * r * h, math.pi * r * r, math.pi * r * r])

        def draw(rng, m):
            face = rng.choice(3, size=m, p=area / area.sum())
            theta = rng.random(m) * 2 * math.pi
            u = rng.random(m)
            c, s = np.cos(theta), np.sin(theta)
            side = face == 0
            rho = np.where(side, r, r * np.sqrt(u))
            z = np.where(side, (u - 0.5) * h, np.where(face == 1, h / 2, -h / 2))
            pts = np.column_stack([rho * c, rho * s, z])
            nrm = np.where(side[:, None], np.column_stack([c, s, np.zeros(m)]),
                           np.column_stack([np.zeros(m), np.zeros(m), np.sign(z)]))
            ok = np.where(side, np.abs(z) <= h / 2 - margin, rho <= r - margin)
            return pts, nrm, face, ok

        p, n, lab = uniform_rejection(draw, count, seed, source=source)
        return Candidates(p, n, mu, lab, source=source, orientation="outward")


def _ellipsoid_uniform(ax: np.ndarray, count: int, seed: int, *, source: str):
    """Uniform-by-area points on the ellipsoid with semi-axes ``ax``: map a uniform unit-sphere
    point u to A·u and accept it with probability |A⁻¹u| / max|A⁻¹u| (the map's area scaling, up
    to the constant det A). Returns points, outward normals (normalised gradient), labels 0."""

    def draw(rng, m):
        u = rng.standard_normal((m, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        ok = rng.random(m) < np.linalg.norm(u / ax, axis=1) * ax.min()  # ratio in (0, 1]
        pts = u * ax
        g = pts / ax ** 2
        return pts, g / np.linalg.norm(g, axis=1, keepdims=True), np.zeros(m, int), ok

    return uniform_rejection(draw, count, seed, source=source)


@dataclass(frozen=True, eq=False)
class Ellipsoid:
    """Ellipsoid x²/a² + y²/b² + z²/c² = 1 with ``semi_axes`` (a, b, c); label 0."""

    semi_axes: np.ndarray
    default_sampling: Mapping | None = field(default=None, repr=False)
    source: str = field(default="ellipsoid", repr=False)

    dim = 3
    DEFAULT_SAMPLING = _DEFAULT_UNIFORM
    METHODS = {"uniform": _UNIFORM}

    def __post_init__(self):
        object.__setattr__(self, "semi_axes", positive_size(self.semi_axes, 3, source=self.source, field="object.semi_axes"))
        object.__setattr__(self, "default_sampling",
                           _freeze_mapping(self.DEFAULT_SAMPLING if self.default_sampling is None else self.default_sampling))

    @property
    def measure(self) -> float:
        return 4.0 / 3.0 * math.pi * float(np.prod(self.semi_axes))

    @property
    def centroid(self) -> np.ndarray:
        return np.zeros(3)

    @property
    def gamma(self) -> float:
        return float(self.semi_axes.min())

    def to_trimesh(self, subdivisions: int = 3) -> trimesh.Trimesh:
        m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
        m.apply_transform(np.diag(np.append(self.semi_axes, 1.0)))
        return m

    def candidates(self, sampling: Mapping | None, mu: float, *, source: str = "ellipsoid") -> Candidates:
        """Exactly ``count`` points uniform by area (see :func:`_ellipsoid_uniform`)."""
        spec = merge_defaults(self.default_sampling, sampling)
        read_spec(spec, self.METHODS, source=source, what="ellipsoid")
        count = spec_count(spec, source=source)
        seed = spec_int(spec, "seed", source=source, default=0, minimum=0)
        p, n, lab = _ellipsoid_uniform(self.semi_axes, count, seed, source=source)
        return Candidates(p, n, mu, lab, source=source, orientation="outward")


@dataclass(frozen=True, eq=False)
class Sphere:
    """Sphere of ``radius`` centred at the origin; label 0."""

    radius: float
    default_sampling: Mapping | None = field(default=None, repr=False)
    source: str = field(default="sphere", repr=False)

    dim = 3
    DEFAULT_SAMPLING = _DEFAULT_UNIFORM
    METHODS = {"uniform": _UNIFORM}

    def __post_init__(self):
        object.__setattr__(self, "radius", positive_size(self.radius, None, source=self.source, field="object.radius"))
        object.__setattr__(self, "default_sampling",
                           _freeze_mapping(self.DEFAULT_SAMPLING if self.default_sampling is None else self.default_sampling))

    @property
    def measure(self) -> float:
        return 4.0 / 3.0 * math.pi * self.radius ** 3

    @property
    def centroid(self) -> np.ndarray:
        return np.zeros(3)

    @property
    def gamma(self) -> float:
        return self.radius

    def to_trimesh(self, subdivisions: int = 3) -> trimesh.Trimesh:
        return trimesh.creation.icosphere(subdivisions=subdivisions, radius=self.radius)

    def candidates(self, sampling: Mapping | None, mu: float, *, source: str = "sphere") -> Candidates:
        """Exactly ``count`` points uniform on the sphere; normals p / r."""
        spec = merge_defaults(self.default_sampling, sampling)
        read_spec(spec, self.METHODS, source=source, what="sphere")
        count = spec_count(spec, source=source)
        seed = spec_int(spec, "seed", source=source, default=0, minimum=0)
        p, n, lab = _ellipsoid_uniform(np.full(3, self.radius), count, seed, source=source)
        return Candidates(p, n, mu, lab, source=source, orientation="outward")
