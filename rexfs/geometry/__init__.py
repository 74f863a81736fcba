"""Objects that produce contact candidates.

Every object is a frozen dataclass with ``dim`` (2 or 3), ``measure`` (area in 2D, volume in 3D:
the REFS paper's *s*), ``centroid``, ``gamma`` (the paper's γ: 2D: distance from the centroid to
the closest outline vertex; 3D: distance from the centroid to the closest face / the surface),
``candidates(sampling, mu, *, source) -> Candidates``, ``default_sampling`` and, for plotting,
``outline_vertices`` (2D) or ``to_trimesh()`` (3D).

The config layer calls :func:`build_object` with the ``[object]`` table and
:func:`sample_candidates` with the ``[sampling]`` table of a TOML config.

``[object]`` keys by ``type``:

==============  ==================================================
outline         ``vertices`` (ccw [[x, y], ...]), ``centre`` = true
box             ``extents`` ([x, y, z] full side lengths)
prism           ``vertices``, ``height``, ``centre`` = true
cylinder        ``radius``, ``height``
sphere          ``radius``
ellipsoid       ``semi_axes``
mesh            ``file`` (relative to the config's folder), ``scale`` = 1, ``centre`` = false
paper_prism     (none; ``[sampling] cells = [along, across]``, default [13, 7])
paper_case1/2   (none)
==============  ==================================================

``[sampling]`` keys (all optional, defaults per object, see each class): ``method`` ("count" /
"spacing" for outlines, "grid" / "uniform" for box and prism, "uniform" otherwise), ``count``,
``spacing``, ``corner_margin`` (outlines), ``margin`` (uniform), ``seed`` (uniform), ``cells``,
``cap_pitch`` (grid), ``sharp_angle_deg``, ``normal_smoothing``, ``max_normal_spread_deg`` (mesh, see
:mod:`rexfs.geometry.mesh`). Keys left out are taken from the object's
``default_sampling`` when the method is the default one.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Union

from ..problem.candidates import Candidates
from ..errors import InputError
from ..data import shared_dir
from .mesh import MeshObject
from .outline import SAMPLING_KEYS, Outline
from .paper_objects import (paper_case1, paper_case1_object, paper_case2, paper_case2_object, paper_prism,
                            paper_prism_count, paper_prism_object, paper_prism_sampling_counts)
from .primitives import Box, Cylinder, Ellipsoid, Prism, Sphere

GeometricObject = Union[Outline, Box, Prism, Cylinder, Sphere, Ellipsoid, MeshObject]

#: object type -> (required keys, optional keys)
OBJECT_KEYS = {
    "outline": ({"vertices"}, {"centre"}),
    "box": ({"extents"}, set()),
    "prism": ({"vertices", "height"}, {"centre"}),
    "cylinder": ({"radius", "height"}, set()),
    "sphere": ({"radius"}, set()),
    "ellipsoid": ({"semi_axes"}, set()),
    "mesh": ({"file"}, {"scale", "centre"}),
    "paper_prism": (set(), set()),
    "paper_case1": (set(), set()),
    "paper_case2": (set(), set()),
}

__all__ = ["Outline", "Box", "Prism", "Cylinder", "Sphere", "Ellipsoid", "MeshObject", "GeometricObject",
           "build_object", "sample_candidates", "paper_prism", "paper_case1", "paper_case2",
           "paper_prism_count", "paper_prism_sampling_counts", "OBJECT_KEYS", "SAMPLING_KEYS"]


def _bool(spec, key, default, source):
    v = spec.get(key, default)
    if not isinstance(v, bool):
        raise InputError(f"must be true or false, got {v!r}", source=source, field=f"object.{key}")
    return v


def build_object(spec: Mapping, *, base_dir: Path, source: str, normals: str = "auto") -> GeometricObject:
    """Build the object described by an ``[object]`` table (see the module docstring); ``normals``
    (the config's ``[candidates] normals``) orients a mesh (:class:`MeshObject`).

    Unknown or missing keys, wrong types and non-positive sizes raise :class:`InputError` with
    ``field="object.<key>"`` and ``source``.
    """
    if not isinstance(spec, Mapping):
        raise InputError("[object] must be a table", source=source, field="object")
    kind = spec.get("type")
    if kind is None:
        raise InputError("missing object type", source=source, field="object.type")
    if not isinstance(kind, str) or kind not in OBJECT_KEYS:
        raise InputError(f"unknown object type {kind!r} (one of {', '.join(OBJECT_KEYS)})",
                         source=source, field="object.type")
    required, optional = OBJECT_KEYS[kind]
    for key in spec:
        if key != "type" and key not in required | optional:
            allowed = ", ".join(sorted(required | optional)) or "none"
            raise InputError(f"unknown key for a {kind} (allowed: {allowed})", source=source, field=f"object.{key}")
    for key in sorted(required):
        if key not in spec:
            raise InputError(f"missing (a {kind} needs {', '.join(sorted(required))})",
                             source=source, field=f"object.{key}")
    s = spec
    if kind == "outline":
        return Outline(s["vertices"], centre=_bool(s, "centre", True, source), source=source)
    if kind == "box":
        return Box(s["extents"], source=source)
    if kind == "prism":
        outline = Outline(s["vertices"], centre=_bool(s, "centre", True, source), source=source)
        return Prism(outline, s["height"], source=source)
    if kind == "cylinder":
        return Cylinder(s["radius"], s["height"], source=source)
    if kind == "sphere":
        return Sphere(s["radius"], source=source)
    if kind == "ellipsoid":
        return Ellipsoid(s["semi_axes"], source=source)
    if kind == "mesh":
        if not isinstance(s["file"], str) or not s["file"]:
            raise InputError(f"must be a file name, got {s['file']!r}", source=source, field="object.file")
        return MeshObject(mesh_path(s["file"], base_dir, source), scale=s.get("scale", 1.0), centre=_bool(s, "centre", False, source), normals=normals,
                          source=source)
    if kind == "paper_prism":
        return paper_prism_object(source=source)
    if kind == "paper_case1":
        return paper_case1_object(source=source)
    return paper_case2_object(source=source)


SHARED_PREFIX = "shared:"


def mesh_path(name: str, base_dir: Path, source: str) -> Path:
    """The file an ``[object] file`` names: relative to the config's folder, or ``shared:<path>`` in the
    shared data folder beside the clone (:func:`rexfs.data.shared_dir`, e.g.
    ``shared:meshes/ycb/mustard_bottle.obj``), wherever the clone is."""
    if name.startswith(SHARED_PREFIX):
        rel = Path(name[len(SHARED_PREFIX):])
        try:
            return shared_dir(str(rel.parent)) / rel.name
        except InputError as e:
            raise InputError(e.detail, source=source, field="object.file") from None
    path = Path(name).expanduser()
    return path if path.is_absolute() else Path(base_dir) / path


def sample_candidates(obj: GeometricObject, sampling: Mapping | None, mu: float, *, source: str) -> Candidates:
    """Candidates of ``obj`` from a ``[sampling]`` table (``None`` or empty: the object's defaults).

    Unknown keys raise :class:`InputError` with ``field="sampling.<key>"``; so do keys that the
    chosen method does not use and bad values.
    """
    sampling = {} if sampling is None else sampling
    if not isinstance(sampling, Mapping):
        raise InputError("[sampling] must be a table", source=source, field="sampling")
    for key in sampling:
        if key not in SAMPLING_KEYS:
            raise InputError(f"unknown key (allowed: {', '.join(sorted(SAMPLING_KEYS))})",
                             source=source, field=f"sampling.{key}")
    return obj.candidates(sampling, mu, source=source)
