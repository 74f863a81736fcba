"""Planar objects: a simple polygon ``Outline`` and its edge candidates.

Conventions
-----------
* Lengths are in the user's unit (whatever the vertices are given in); areas in unit².
* Vertices are listed **counter-clockwise** (positive signed area), without repeating the first
  vertex at the end. Edge ``e`` runs from vertex ``e`` to vertex ``e + 1`` (mod k).
* The outward normal of a ccw edge with direction ``(dx, dy)`` and length ``L`` is ``(dy, -dx) / L``.
* Candidate labels are edge indices.

This module also holds the small sampling-spec helpers shared by the other geometry modules
(:func:`read_spec` and friends): a sampling spec is the ``[sampling]`` table of a config, a mapping
with keys among :data:`SAMPLING_KEYS`. Bad values raise :class:`~rexfs.errors.InputError` with
``field="sampling.<key>"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from ..problem.candidates import Candidates
from ..errors import InputError
from ..validate import check_candidate_count

# --------------------------------------------------------------------------------------------
# sampling-spec helpers (shared by outline, primitives, mesh)
# --------------------------------------------------------------------------------------------

#: every key a ``[sampling]`` table may contain
SAMPLING_KEYS = frozenset({"method", "count", "spacing", "margin", "corner_margin", "seed", "cells",
                           "cap_pitch", "sharp_angle_deg", "normal_smoothing", "max_normal_spread_deg"})


def _freeze_mapping(m: Mapping | None) -> Mapping:
    return MappingProxyType(dict(m or {}))


def merge_defaults(defaults: Mapping, sampling: Mapping | None) -> dict:
    """``sampling`` on top of ``defaults``; the defaults are dropped when ``sampling`` names another
    method (their keys would not apply)."""
    sampling = dict(sampling or {})
    if "method" in sampling and sampling["method"] != defaults.get("method"):
        return sampling
    return {**defaults, **sampling}


def read_spec(sampling: Mapping, methods: Mapping[str, frozenset], *, source: str, what: str) -> str:
    """Check the keys of a sampling spec; return its method.

    ``methods`` maps each method the object supports to the keys that method uses (``method``
    itself is implied). Unknown keys, an unsupported method and keys the method does not use raise
    :class:`InputError`.
    """
    if not isinstance(sampling, Mapping):
        raise InputError("the sampling spec must be a table", source=source, field="sampling")
    for key in sampling:
        if key not in SAMPLING_KEYS:
            raise InputError(f"unknown key (allowed: {', '.join(sorted(SAMPLING_KEYS))})",
                             source=source, field=f"sampling.{key}")
    method = sampling.get("method")
    if method is None:
        raise InputError("missing sampling method", source=source, field="sampling.method")
    if not isinstance(method, str) or method not in methods:
        raise InputError(f"{what} supports method {' or '.join(repr(m) for m in methods)}, got {method!r}",
                         source=source, field="sampling.method")
    for key in sampling:
        if key != "method" and key not in methods[method]:
            raise InputError(f"not used by method {method!r} on a {what}", source=source, field=f"sampling.{key}")
    return method


def spec_int(spec: Mapping, key: str, *, source: str, default=None, minimum: int = 1) -> int:
    """Integer ``spec[key]`` (``>= minimum``); ``default`` if absent (``None``: required)."""
    if key not in spec:
        if default is None:
            raise InputError("missing", source=source, field=f"sampling.{key}")
        return default
    v = spec[key]
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise InputError(f"must be an integer, got {v!r}", source=source, field=f"sampling.{key}")
    if v < minimum:
        raise InputError(f"must be >= {minimum}, got {v}", source=source, field=f"sampling.{key}")
    return int(v)


def spec_count(spec: Mapping, *, source: str) -> int:
    """``spec["count"]``: a number of candidates, 1 ... :data:`rexfs.validate.MAX_CANDIDATES`."""
    count = spec_int(spec, "count", source=source)
    check_candidate_count(count, source=source, field="sampling.count")
    return count


def spec_float(spec: Mapping, key: str, *, source: str, default=None, positive: bool = False,
               upper: float | None = None) -> float:
    """Finite real ``spec[key]``, ``>= 0`` (``> 0`` if ``positive``, ``< upper`` if given)."""
    if key not in spec:
        if default is None:
            raise InputError("missing", source=source, field=f"sampling.{key}")
        return float(default)
    v = spec[key]
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
        raise InputError(f"must be a finite number, got {v!r}", source=source, field=f"sampling.{key}")
    if v < 0 or (positive and v == 0):
        raise InputError(f"must be {'> 0' if positive else '>= 0'}, got {v}", source=source, field=f"sampling.{key}")
    if upper is not None and v >= upper:
        raise InputError(f"must be < {upper}, got {v}", source=source, field=f"sampling.{key}")
    return float(v)


def spec_cells(spec: Mapping, *, source: str, default, lengths=(2,)) -> tuple[int, ...]:
    """``spec["cells"]``: a list of positive integers whose length is one of ``lengths``."""
    v = spec.get("cells", default)
    ok = isinstance(v, (list, tuple)) and len(v) in lengths and all(
        isinstance(c, (int, np.integer)) and not isinstance(c, bool) and c >= 1 for c in v)
    if not ok:
        want = " or ".join(str(n) for n in lengths)
        raise InputError(f"must be a list of {want} positive integers, got {v!r}", source=source, field="sampling.cells")
    check_candidate_count(float(np.prod([float(c) for c in v])), source=source, field="sampling.cells")
    return tuple(int(c) for c in v)


def largest_remainder(total: int, weights: np.ndarray) -> np.ndarray:
    """Split ``total`` into non-negative integers proportional to ``weights`` (exact sum).

    Floors of the quotas, then one more to the largest fractional parts (ties: lower index first).
    """
    w = np.asarray(weights, dtype=float)
    quota = total * w / w.sum()
    n = np.floor(quota).astype(int)
    rest = total - n.sum()
    order = np.argsort(-(quota - n), kind="stable")
    n[order[:rest]] += 1
    return n


# --------------------------------------------------------------------------------------------
# planar helpers
# --------------------------------------------------------------------------------------------

def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def signed_area(v: np.ndarray) -> float:
    """Shoelace signed area of a closed polygon (positive if ccw)."""
    w = np.roll(v, -1, axis=0)
    return 0.5 * float(_cross(v, w).sum())


def polygon_centroid(v: np.ndarray) -> np.ndarray:
    """Area centroid of a simple polygon (standard formula)."""
    w = np.roll(v, -1, axis=0)
    c = _cross(v, w)
    return ((v + w) * c[:, None]).sum(axis=0) / (3.0 * c.sum())


def points_in_polygon(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test of points ``p`` (m, 2) against vertices ``v`` (k, 2)."""
    a, b = v[None, :, :], np.roll(v, -1, axis=0)[None, :, :]
    px, py = p[:, None, 0], p[:, None, 1]
    straddle = (a[..., 1] > py) != (b[..., 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xcross = a[..., 0] + (py - a[..., 1]) * (b[..., 0] - a[..., 0]) / (b[..., 1] - a[..., 1])
    return (straddle & (px < xcross)).sum(axis=1) % 2 == 1


def distance_to_segments(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of each point ``p`` (m, d) to the closest of the segments ``a[j]-b[j]`` (s, d)."""
    d = b - a
    t = np.einsum("msd,sd->ms", p[:, None, :] - a[None], d) / np.einsum("sd,sd->s", d, d)
    t = np.clip(t, 0.0, 1.0)
    closest = a[None] + t[..., None] * d[None]
    return np.linalg.norm(p[:, None, :] - closest, axis=2).min(axis=1)


def _segments_touch(p1, p2, q1, q2, eps):
    """Whether segments p1-p2 and q1-q2 (arrays (m, 2)) intersect or touch (within ``eps``)."""
    d1, d2 = _cross(q2 - q1, p1 - q1), _cross(q2 - q1, p2 - q1)
    d3, d4 = _cross(p2 - p1, q1 - p1), _cross(p2 - p1, q2 - p1)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)

    def on(a, b, c):  # c within the bounding box of a-b
        lo, hi = np.minimum(a, b) - eps, np.maximum(a, b) + eps
        return ((c >= lo) & (c <= hi)).all(axis=-1)

    touch = ((np.abs(d1) <= eps) & on(q1, q2, p1)) | ((np.abs(d2) <= eps) & on(q1, q2, p2)) | \
            ((np.abs(d3) <= eps) & on(p1, p2, q1)) | ((np.abs(d4) <= eps) & on(p1, p2, q2))
    return proper | touch


def check_simple_ccw(v, *, source: str, field: str) -> np.ndarray:
    """Validate a polygon vertex list; return it as a float (k, 2) array.

    Raises :class:`InputError` for a bad shape, non-finite values, < 3 vertices, repeated vertices,
    zero area, clockwise order or self-intersection.
    """
    try:
        v = np.array(v, dtype=float)
    except (TypeError, ValueError):
        raise InputError("vertices must be a list of [x, y] pairs of numbers", source=source, field=field) from None
    if v.ndim != 2 or v.shape[1] != 2:
        raise InputError(f"vertices must be a list of [x, y] pairs, got shape {v.shape}", source=source, field=field)
    if len(v) < 3:
        raise InputError(f"a polygon needs at least 3 vertices, got {len(v)}", source=source, field=field)
    if not np.isfinite(v).all():
        raise InputError("non-finite vertex coordinate", source=source, field=field)
    k = len(v)
    scale = float(np.ptp(v, axis=0).max())
    eps_len = 1e-12 * max(scale, 1e-300)
    gap = np.linalg.norm(v[:, None, :] - v[None, :, :], axis=2)
    np.fill_diagonal(gap, np.inf)
    if (gap <= eps_len).any():
        i, j = sorted(np.unravel_index(int(np.argmin(gap)), gap.shape))
        hint = " (do not repeat the first vertex at the end)" if (i, j) == (0, k - 1) else ""
        raise InputError(f"vertices {i} and {j} coincide{hint}", source=source, field=field)
    area = signed_area(v)
    if abs(area) <= 1e-12 * scale * scale:
        raise InputError("polygon has zero area", source=source, field=field)
    if area < 0:
        raise InputError("vertices must be counter-clockwise (signed area is negative)", source=source, field=field)
    eps = 1e-12 * scale * scale
    a, b = v, np.roll(v, -1, axis=0)
    # adjacent edges must not fold back onto each other
    d_in, d_out = b - a, np.roll(b - a, -1, axis=0)
    fold = (np.abs(_cross(d_in, d_out)) <= eps * 1e3) & ((d_in * d_out).sum(axis=1) < 0)
    # non-adjacent edges must not meet
    i, j = np.triu_indices(k, 2)
    keep = ~((i == 0) & (j == k - 1))
    i, j = i[keep], j[keep]
    hit = _segments_touch(a[i], b[i], a[j], b[j], eps) if len(i) else np.zeros(0, bool)
    if fold.any() or hit.any():
        e = (int(np.argmax(fold)), (int(np.argmax(fold)) + 1) % k) if fold.any() else \
            (int(i[np.argmax(hit)]), int(j[np.argmax(hit)]))
        raise InputError(f"polygon is self-intersecting (edges {e[0]} and {e[1]})", source=source, field=field)
    return v


def ear_clip(v: np.ndarray) -> np.ndarray:
    """Triangulate a simple ccw polygon by ear clipping; returns (k - 2, 3) vertex indices (ccw)."""
    idx = list(range(len(v)))
    tris = []
    while len(idx) > 3:
        m = len(idx)
        for t in range(m):
            i0, i1, i2 = idx[t - 1], idx[t], idx[(t + 1) % m]
            a, b, c = v[i0], v[i1], v[i2]
            if _cross(b - a, c - b) <= 0:  # reflex or flat corner
                continue
            others = np.array([v[q] for q in idx if q not in (i0, i1, i2)])
            if len(others):
                inside = (_cross(b - a, others - a) >= 0) & (_cross(c - b, others - b) >= 0) & \
                         (_cross(a - c, others - c) >= 0)
                if inside.any():
                    continue
            tris.append((i0, i1, i2))
            del idx[t]
            break
        else:  # only collinear leftovers: fan them (zero-area triangles)
            tris.extend((idx[0], idx[s], idx[s + 1]) for s in range(1, len(idx) - 1))
            idx = idx[:3]
            break
    tris.append(tuple(idx))
    return np.array(tris, dtype=int)


def grid_in_polygon(v: np.ndarray, pitch: float) -> np.ndarray:
    """Cell centres of a square grid of ``pitch`` anchored at ``v[0]`` and aligned with the first
    edge, kept if strictly inside the polygon (distance to the boundary > 1e-9 · size).

    Returned in row-major order: index ``i`` along the first edge outer, ``j`` across inner.
    """
    u = (v[1] - v[0]) / np.linalg.norm(v[1] - v[0])
    w = np.array([-u[1], u[0]])  # inward side of a ccw first edge
    rel = v - v[0]
    s, t = rel @ u, rel @ w
    i = np.arange(math.floor(s.min() / pitch), math.ceil(s.max() / pitch))
    j = np.arange(math.floor(t.min() / pitch), math.ceil(t.max() / pitch))
    ii, jj = np.meshgrid(i, j, indexing="ij")
    p = v[0] + ((ii.ravel() + 0.5) * pitch)[:, None] * u + ((jj.ravel() + 0.5) * pitch)[:, None] * w
    size = float(np.ptp(v, axis=0).max())
    keep = points_in_polygon(p, v)
    keep[keep] = distance_to_segments(p[keep], v, np.roll(v, -1, axis=0)) > 1e-9 * size
    return p[keep]


# --------------------------------------------------------------------------------------------
# Outline
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Outline:
    """A simple (convex or not) polygon, counter-clockwise; the planar object.

    ``centre=True`` translates the vertices so that the area centroid is the origin
    (``shift`` is the translation that was added). ``source`` names the config in error messages.
    ``default_sampling`` is the spec used for keys
    that a sampling table leaves out (see :func:`merge_defaults`).

    Attributes: ``dim`` = 2, ``measure`` = area, ``centroid`` (2,), ``gamma`` = distance from the
    centroid to the closest vertex (the REFS paper's γ), ``outline_vertices`` (k, 2).
    """

    vertices: np.ndarray
    centre: bool = True
    default_sampling: Mapping | None = field(default=None, repr=False)
    source: str = field(default="outline", repr=False)
    shift: np.ndarray = field(init=False, repr=False)

    dim = 2
    polyhedral = True  # its pieces' normals are the surface's (rexfs.problem.margins, position tolerance)
    DEFAULT_SAMPLING = {"method": "count", "count": 100, "corner_margin": 0.0}
    METHODS = {"count": frozenset({"count", "corner_margin"}),
               "spacing": frozenset({"spacing", "corner_margin"})}

    def __post_init__(self):
        v = check_simple_ccw(self.vertices, source=self.source, field="object.vertices")
        shift = -polygon_centroid(v) if self.centre else np.zeros(2)
        v = v + shift
        v.setflags(write=False)
        shift.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "shift", shift)
        object.__setattr__(self, "default_sampling",
                           _freeze_mapping(self.DEFAULT_SAMPLING if self.default_sampling is None else self.default_sampling))

    # --- geometry -----------------------------------------------------------------------------
    @property
    def outline_vertices(self) -> np.ndarray:
        return self.vertices

    @property
    def measure(self) -> float:
        """Area (unit²)."""
        return signed_area(self.vertices)

    area = measure

    @property
    def centroid(self) -> np.ndarray:
        return np.zeros(2) if self.centre else polygon_centroid(self.vertices)

    @property
    def gamma(self) -> float:
        """Distance from the centroid to the closest vertex."""
        return float(np.linalg.norm(self.vertices - self.centroid, axis=1).min())

    @property
    def edge_vectors(self) -> np.ndarray:
        return np.roll(self.vertices, -1, axis=0) - self.vertices

    @property
    def edge_lengths(self) -> np.ndarray:
        return np.linalg.norm(self.edge_vectors, axis=1)

    @property
    def edge_normals(self) -> np.ndarray:
        """Outward unit normals (dy, -dx) / L of the edges."""
        d = self.edge_vectors
        return np.column_stack([d[:, 1], -d[:, 0]]) / self.edge_lengths[:, None]

    @property
    def is_convex(self) -> bool:
        d = self.edge_vectors
        return bool((_cross(d, np.roll(d, -1, axis=0)) >= 0).all())

    # --- sampling -----------------------------------------------------------------------------
    def edge_points(self, per_edge, margin: float = 0.0):
        """``per_edge[e]`` evenly spaced cell-centre points on each edge, keeping ``margin`` free
        at both ends: at distance ``margin + (k + 0.5) / N · (L - 2 margin)`` from the edge start.
        Returns ``(points, normals, labels)`` in edge order."""
        per_edge = np.asarray(per_edge, dtype=int)
        e = np.repeat(np.arange(len(per_edge)), per_edge)
        k = np.arange(len(e)) - np.repeat(np.cumsum(per_edge) - per_edge, per_edge)
        L = self.edge_lengths[e]
        s = (margin + (k + 0.5) / per_edge[e] * (L - 2 * margin)) / L
        pts = self.vertices[e] + s[:, None] * self.edge_vectors[e]
        return pts, self.edge_normals[e], e

    def candidates(self, sampling: Mapping | None, mu: float, *, source: str = "outline") -> Candidates:
        """Candidates along the edges.

        ``method="count"``: ``count`` points in total, split over the edges proportionally to their
        usable length ``L - 2·corner_margin`` (largest-remainder rounding, exact total).
        ``method="spacing"``: ``max(1, round((L - 2·corner_margin) / spacing))`` points per edge.
        Points are cell centres of the usable part of each edge; labels are edge indices.
        """
        spec = merge_defaults(self.default_sampling, sampling)
        method = read_spec(spec, self.METHODS, source=source, what="outline")
        margin = spec_float(spec, "corner_margin", source=source, default=0.0)
        usable = self.edge_lengths - 2 * margin
        if (usable <= 0).any():
            e = int(np.argmax(usable <= 0))
            raise InputError(f"corner margin {margin} leaves nothing of edge {e} (length {self.edge_lengths[e]:.6g})",
                             source=source, field="sampling.corner_margin")
        if method == "count":
            per_edge = largest_remainder(spec_count(spec, source=source), usable)
        else:
            spacing = spec_float(spec, "spacing", source=source, positive=True)
            check_candidate_count(float((usable / spacing).sum()), source=source, field="sampling.spacing")
            per_edge = np.maximum(1, np.round(usable / spacing).astype(int))
        pts, nrm, lab = self.edge_points(per_edge, margin)
        return Candidates(pts, nrm, mu, lab, source=source, orientation="outward")
