"""Triangle-mesh objects read with trimesh (STL, OBJ, PLY, OFF, GLB, ...).

Conventions
-----------
* Coordinates are the file's (times ``scale``); ``centre=True`` moves the centroid to the origin,
  otherwise the file's frame is kept and ``centroid`` reports where the centroid is.
* Orientation (``normals``, the config's ``[candidates] normals``): ``"auto"`` refuses a watertight
  mesh whose faces are wound inward (negative signed volume: its normals point into the object)
  and orients an open mesh's faces by trimesh's best guess; ``"outward"`` trusts the file's
  winding; ``"inward"`` inverts every face on load.
* Watertight mesh: ``measure`` = |volume|, ``centroid`` = centre of mass. Open mesh: ``measure`` =
  convex-hull volume, ``centroid`` = bounding-box centre, and ``notes`` says so.
* ``gamma`` = minimum distance from the centroid to the surface.
* Normals are the sampled triangles' face normals; labels are facet ids (``mesh.facets``: groups of
  coplanar adjacent triangles), triangles outside every facet get ids after the last facet.
* Neighbourhood of a candidate (``normal_smoothing``, ``max_normal_spread_deg``): the surface within
  radius r of the point, as the faces of the mesh subdivided to edges <= r / 3 whose centroid lies
  within r, weighted by area, less the faces facing away from the candidate's own triangle (normal
  at more than 90 degrees to it: the far side of a wall thinner than r). ``normal_smoothing = r``
  replaces the normal by the neighbourhood's area-weighted mean normal (outward: every face kept is
  within 90 degrees of the triangle's normal); ``max_normal_spread_deg`` drops candidates whose
  spread (the largest angle between a neighbourhood face's normal and that mean) exceeds it, over
  r = ``normal_smoothing`` or, when that is not given, r = 2 % of the bounding-box diagonal. Dropped
  rows go with their labels; ``Candidates.source`` reports the count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from ..problem.candidates import Candidates
from ..errors import InputError
from .outline import _freeze_mapping, merge_defaults, read_spec, spec_count, spec_float, spec_int


def _load(path: Path, source: str) -> trimesh.Trimesh:
    if not path.is_file():
        raise InputError(f"mesh file not found: {path}", source=source, field="object.file")
    try:  # unprocessed: trimesh's processing would drop non-finite vertices and their faces unsaid
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds for unreadable files
        raise InputError(f"cannot read mesh {path.name}: {type(exc).__name__}: {exc}",
                         source=source, field="object.file") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"{path.name} holds no triangle mesh", source=source, field="object.file")
    bad = ~np.isfinite(np.asarray(mesh.vertices, dtype=float)).all(axis=1)
    if bad.any():
        raise InputError(f"{path.name} has {int(bad.sum())} vertex(es) with non-finite coordinates (NaN or inf), "
                         f"the first at vertex {int(np.argmax(bad))} (0-based)", source=source, field="object.file")
    mesh.process()  # what loading does by default: merge duplicate vertices
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    mesh.remove_unreferenced_vertices()
    keep = mesh.nondegenerate_faces()
    if not keep.all():
        mesh.update_faces(keep)
        mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise InputError(f"{path.name} has only degenerate triangles", source=source, field="object.file")
    return mesh


def closest_surface_distance(mesh: trimesh.Trimesh, points: np.ndarray, chunk: int = 200_000) -> np.ndarray:
    """Brute-force (vectorised) distance from ``points`` (m, 3) to the mesh surface."""
    tri = mesh.triangles
    out = np.empty(len(points))
    step = max(1, chunk // len(tri))
    for s in range(0, len(points), step):
        p = points[s:s + step]
        cp = trimesh.triangles.closest_point(np.tile(tri, (len(p), 1, 1)), np.repeat(p, len(tri), axis=0))
        out[s:s + step] = np.linalg.norm(cp - np.repeat(p, len(tri), axis=0), axis=1).reshape(len(p), -1).min(axis=1)
    return out


@dataclass(frozen=True, eq=False)
class MeshObject:
    """A triangle mesh read from ``file`` (see the module docstring for conventions).

    ``scale`` multiplies the coordinates (before centring); ``notes`` lists what was assumed or
    repaired while loading.
    """

    file: Path
    scale: float = 1.0
    centre: bool = False
    normals: str = "auto"
    default_sampling: Mapping | None = field(default=None, repr=False)
    source: str | None = field(default=None, repr=False)
    mesh: trimesh.Trimesh = field(init=False, repr=False)
    notes: tuple = field(init=False, default=())
    _centroid: np.ndarray = field(init=False, repr=False, default=None)
    _labels: np.ndarray = field(init=False, repr=False, default=None)

    dim = 3
    polyhedral = True  # its pieces' normals are the surface's (rexfs.problem.margins, position tolerance)
    DEFAULT_SAMPLING = {"method": "uniform", "count": 200, "seed": 0}
    METHODS = {"uniform": frozenset({"count", "seed", "margin", "sharp_angle_deg", "normal_smoothing",
                                     "max_normal_spread_deg"})}
    SPREAD_RADIUS = 0.02  # default neighbourhood radius of max_normal_spread_deg, times the bbox diagonal
    MAX_PIECES = 2e6  # bound on the triangles of the mesh subdivided for the neighbourhoods

    def __post_init__(self):
        path = Path(self.file)
        src = self.source or str(path)
        scale = self.scale
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not math.isfinite(scale) or scale <= 0:
            raise InputError(f"must be a positive number, got {scale!r}", source=src, field="object.scale")
        mesh = _load(path, src)
        notes = []
        if scale != 1.0:
            mesh.apply_scale(float(scale))
        if not mesh.is_winding_consistent:
            trimesh.repair.fix_winding(mesh)
            notes.append("face winding was inconsistent and has been repaired")
            if not mesh.is_winding_consistent:
                raise InputError(f"{path.name}: inconsistent face winding, normals cannot be oriented",
                                 source=src, field="object.file")
        if self.normals not in ("auto", "outward", "inward"):
            raise InputError(f"must be auto, outward or inward, got {self.normals!r}", source=src,
                             field="candidates.normals")
        if self.normals == "inward":
            mesh.invert()
            notes.append("faces inverted on load (normals = inward)")
        if mesh.is_watertight:
            if self.normals == "auto" and mesh.volume < 0:
                raise InputError(f"{path.name}: the faces are wound inward (signed volume {mesh.volume:.3g} < 0), so "
                                 "the normals point into the object; set [candidates] normals = \"inward\" to flip "
                                 "them on load, or fix the mesh", source=src, field="object.file")
            centroid = np.array(mesh.center_mass, dtype=float)
        else:
            if self.normals == "auto":
                trimesh.repair.fix_normals(mesh)
            notes.append("mesh is not watertight: measure is the convex-hull volume, centroid the "
                         "bounding-box centre" + (", normal orientation is a best guess" if self.normals == "auto"
                                                   else ""))
            centroid = mesh.bounds.mean(axis=0)
        if self.centre:
            mesh.apply_translation(-centroid)
        object.__setattr__(self, "file", path)
        object.__setattr__(self, "scale", float(scale))
        object.__setattr__(self, "source", src)
        object.__setattr__(self, "mesh", mesh)
        object.__setattr__(self, "notes", tuple(notes))
        object.__setattr__(self, "default_sampling",
                           _freeze_mapping(self.DEFAULT_SAMPLING if self.default_sampling is None else self.default_sampling))
        object.__setattr__(self, "_centroid", np.zeros(3) if self.centre else centroid)
        object.__setattr__(self, "_labels", self._face_labels(mesh))

    @staticmethod
    def _face_labels(mesh) -> np.ndarray:
        labels = np.full(len(mesh.faces), -1)
        for k, faces in enumerate(mesh.facets):
            labels[faces] = k
        rest = labels < 0
        labels[rest] = len(mesh.facets) + np.arange(int(rest.sum()))
        return labels

    @property
    def watertight(self) -> bool:
        return bool(self.mesh.is_watertight)

    @property
    def measure(self) -> float:
        """Volume (unit³): |volume| if watertight, else the convex hull's volume."""
        return float(abs(self.mesh.volume) if self.watertight else self.mesh.convex_hull.volume)

    @property
    def centroid(self) -> np.ndarray:
        return self._centroid.copy()

    @property
    def gamma(self) -> float:
        """Minimum distance from the centroid to the surface."""
        return float(closest_surface_distance(self.mesh, self._centroid[None])[0])

    def to_trimesh(self) -> trimesh.Trimesh:
        return self.mesh.copy()

    def sharp_edges(self, sharp_angle_deg: float = 30.0) -> np.ndarray:
        """(s, 2, 3) segments: edges whose dihedral angle exceeds ``sharp_angle_deg``, plus open
        boundary edges (one adjacent triangle)."""
        m = self.mesh
        sharp = m.face_adjacency_edges[m.face_adjacency_angles > math.radians(sharp_angle_deg)]
        boundary = m.edges_sorted[trimesh.grouping.group_rows(m.edges_sorted, require_count=1)]
        return m.vertices[np.vstack([sharp, boundary]).astype(int)]

    def candidates(self, sampling: Mapping | None, mu: float, *, source: str | None = None) -> Candidates:
        """``method="uniform"``: exactly ``count`` points uniform by area (trimesh
        ``sample_surface``, seeded with ``seed``), rejecting points closer than ``margin`` to a
        sharp edge (dihedral angle > ``sharp_angle_deg``, default 30°) or open boundary edge; then
        ``normal_smoothing`` and ``max_normal_spread_deg`` (see the module docstring) act on them."""
        source = source or self.source
        spec = merge_defaults(self.default_sampling, sampling)
        read_spec(spec, self.METHODS, source=source, what="mesh")
        count = spec_count(spec, source=source)
        seed = spec_int(spec, "seed", source=source, default=0, minimum=0)
        margin = spec_float(spec, "margin", source=source, default=0.0)
        angle = spec_float(spec, "sharp_angle_deg", source=source, default=30.0, positive=True, upper=180.0)
        segs = self.sharp_edges(angle) if margin > 0 else np.zeros((0, 2, 3))
        rng = np.random.default_rng(seed)
        if len(segs) == 0:
            pts, face = trimesh.sample.sample_surface(self.mesh, count, seed=rng)
        else:
            pts, face = self._sample_away_from(segs, margin, count, rng, source)
        normals, labels = self.mesh.face_normals[face], self._labels[face]
        smoothing, spread = (spec_float(spec, key, source=source, positive=True) if key in spec else None
                             for key in ("normal_smoothing", "max_normal_spread_deg"))
        if spread is not None and spread > 180.0:
            raise InputError(f"must be <= 180, got {spread:g}", source=source, field="sampling.max_normal_spread_deg")
        if smoothing is None and spread is None:
            return Candidates(pts, normals, mu, labels, source=source, orientation="outward")
        radius = smoothing or self.SPREAD_RADIUS * float(np.linalg.norm(self.mesh.extents))
        if self.mesh.area / (radius / 3.0) ** 2 > self.MAX_PIECES:
            raise InputError(f"{radius:g} is too small for this mesh (surface area {self.mesh.area:.3g}): its "
                             f"neighbourhoods would need over {self.MAX_PIECES:.0e} triangles",
                             source=source, field="sampling.normal_smoothing")
        mean, angle = self.neighbourhood_normals(pts, normals, radius)
        if smoothing is not None:
            normals = mean
        if spread is None:
            return Candidates(pts, normals, mu, labels, source=source, orientation="outward")
        keep = angle <= math.radians(spread)
        if not keep.any():
            raise InputError(f"every candidate's neighbourhood normals spread more than {spread:g} degrees",
                             source=source, field="sampling.max_normal_spread_deg")
        note = f" ({int((~keep).sum())} of {len(pts)} candidates dropped: normal spread > {spread:g} deg)"
        return Candidates(pts[keep], normals[keep], mu, labels[keep], source=source + note, orientation="outward")

    def neighbourhood_normals(self, points: np.ndarray, normals: np.ndarray, radius: float):
        """Area-weighted mean unit normal (m, 3) and spread (m,) (radians: the largest angle between
        a face's normal and the mean) of the neighbourhoods of radius ``radius`` of ``points`` whose
        triangles have normals ``normals`` (see the module docstring). Every point lies within r / 3
        of the centroid of a piece of its own triangle, so no neighbourhood is empty."""
        m = self.mesh
        v, f, parent = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, radius / 3.0, return_index=True)
        area, fn = trimesh.triangles.area(v[f]), m.face_normals[parent]
        near = cKDTree(v[f].mean(axis=1)).query_ball_point(points, radius)
        lens = np.fromiter((len(x) for x in near), int, len(near))
        pi = np.repeat(np.arange(len(points)), lens)
        fi = np.fromiter((j for x in near for j in x), int, int(lens.sum()))
        facing = np.einsum("ij,ij->i", fn[fi], normals[pi]) > -1e-9  # not the far side of a thin wall
        pi, fi = pi[facing], fi[facing]
        mean = np.zeros_like(normals)
        np.add.at(mean, pi, area[fi, None] * fn[fi])
        mean /= np.linalg.norm(mean, axis=1, keepdims=True)
        cos = np.ones(len(points))
        np.minimum.at(cos, pi, np.einsum("ij,ij->i", fn[fi], mean[pi]))
        return mean, np.arccos(np.clip(cos, -1.0, 1.0))

    def _sample_away_from(self, segs, margin, count, rng, source):
        a, b = segs[:, 0], segs[:, 1]
        d = b - a
        dd = np.einsum("ij,ij->i", d, d)
        tree = cKDTree(0.5 * (a + b))
        radius = margin + 0.5 * float(np.sqrt(dd.max()))
        kept_p, kept_f, got, drawn, batch = [], [], 0, 0, 2 * count + 64
        while got < count:
            p, f = trimesh.sample.sample_surface(self.mesh, batch, seed=rng)
            near = tree.query_ball_point(p, radius)
            lens = np.fromiter((len(x) for x in near), int, len(near))
            pi = np.repeat(np.arange(len(p)), lens)
            si = np.fromiter((s for x in near for s in x), int, int(lens.sum()))
            t = np.clip(np.einsum("ij,ij->i", p[pi] - a[si], d[si]) / dd[si], 0.0, 1.0)
            dist = np.linalg.norm(p[pi] - (a[si] + t[:, None] * d[si]), axis=1)
            bad = np.zeros(len(p), bool)
            np.logical_or.at(bad, pi, dist < margin)
            kept_p.append(p[~bad])
            kept_f.append(f[~bad])
            got += int((~bad).sum())
            drawn += batch
            rate = got / drawn
            if got < count and drawn > 50 * count + 10_000 and rate < 0.01:
                raise InputError("margin leaves (almost) no surface away from sharp edges",
                                 source=source, field="sampling.margin")
            batch = int(min(1_000_000, 1.25 * (count - got) / max(rate, 0.01) + 64))
        return np.concatenate(kept_p)[:count], np.concatenate(kept_f)[:count]
