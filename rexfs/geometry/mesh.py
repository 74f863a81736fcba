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
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many kinds for unreadable files
        raise InputError(f"cannot read mesh {path.name}: {type(exc).__name__}: {exc}",
                         source=source, field="object.file") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"{path.name} holds no triangle mesh", source=source, field="object.file")
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    mesh.remove_unreferenced_vertices()
    if not np.isfinite(mesh.vertices).all():
        raise InputError(f"{path.name} has non-finite vertex coordinates", source=source, field="object.file")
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
    DEFAULT_SAMPLING = {"method": "uniform", "count": 200, "seed": 0}
    METHODS = {"uniform": frozenset({"count", "seed", "margin", "sharp_angle_deg"})}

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
        sharp edge (dihedral angle > ``sharp_angle_deg``, default 30°) or open boundary edge."""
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
        return Candidates(pts, self.mesh.face_normals[face], mu, self._labels[face], source=source)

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
