"""Interactive 3D views of a job's result: ``scene.glb`` (glTF binary, exported by trimesh) and
``view.html`` beside ``result.json``.

``view.html`` is self-contained and works offline: the vendored three.js r160 modules
(``rexfs/viz/static/``, MIT) and the GLB are inlined (an import map of ``data:`` URLs, the GLB in
base64) under a Content-Security-Policy of ``default-src 'none'``, so the page cannot fetch
anything. Orbit (drag), zoom (wheel), pan (right drag); a legend; rho in N; a checkbox per layer.

The scene's nodes are named ``<layer>-<item>``; a layer is what one checkbox switches:
``object``, ``candidates`` (points; black when in one of the top-K grasps), ``contacts``,
``cones`` (friction cones of half-angle atan(mu), apex at the contact, around the outward normal:
the pushing forces drawn as arrows ending at the contact lie inside), ``forces`` (the contact
forces at the worst vertex of W_R, N), ``rank2`` ... (the other top-K grasps), ``polished``
(the contacts after polishing, joined to where they started), ``robot``, ``frames``, ``targets``
(robot scenes also show the floor z = 0 in 0.1 m squares); a physics view (:func:`physics_scene`) has
one layer ``vertex<j>`` per W_R vertex shown, our planned force and MuJoCo's at each contact.
Lengths are the result's (m for robots); arrows are scaled so that the largest force is 0.4 of
the object's size. The page's body carries ``data-contacts``, ``data-cones`` and
``data-candidates`` counted from the loaded scene (the nodes of those layers, the candidate
points), ``data-layers`` (JSON: the number of nodes of each layer) and ``data-ready="1"`` once it is
drawn (``data-error`` if it failed). The layers in the page's ``off`` list start unchecked.
"""

from __future__ import annotations

import base64
import html
import json
import os
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np
import trimesh

from ..io import write_text_atomic

__all__ = ["Builder", "add_view", "search_scene", "closure_scene", "reach_scene", "grasp_scene", "physics_scene",
           "page_html", "serve"]

SCENE, VIEW = "scene.glb", "view.html"
VIEW_FILES = {"scene": SCENE, "view": VIEW}  # a job's view: the ``files`` keys and names add_view writes
PHYSICS_FILES = {"physics_scene": "physics.glb", "physics_view": "physics.html"}  # ``rexfs simulate``'s view
PHYSICS_SHOWN = 4  # the W_R vertices a physics view shows: the worst first
STATIC = Path(__file__).resolve().parent / "static"

COLORS = {"object": "#7fb8d6", "candidates": "#707070", "in_top": "#111111", "contacts": "#d62728",
          "cones": "#f5a623", "forces": "#1f5fbf", "polished": "#2ca02c", "robot": "#555555",
          "links": "#8c8c8c", "faces": "#ff7f0e", "reachable": "#2ca02c", "unreachable": "#d62728",
          "unknown": "#1f77b4", "numerical_failure": "#000000", "planned": "#1f5fbf", "mujoco": "#e6550d",
          "planes": "#9467bd"}
RANKS = ("#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")  # rank 2, 3, ... (cycled)
AXES = ("#e41a1c", "#4daf4a", "#377eb8")  # x, y, z


def _rgba(color: str, alpha: float = 1.0) -> list:
    c = color.lstrip("#")
    return [int(c[i:i + 2], 16) / 255 for i in (0, 2, 4)] + [alpha]


def _painted(mesh: trimesh.Trimesh, color: str, alpha: float = 1.0) -> trimesh.Trimesh:
    """``mesh`` with one glTF PBR material (translucent below alpha 1, both sides drawn)."""
    from trimesh.visual.material import PBRMaterial

    mesh.visual = trimesh.visual.TextureVisuals(material=PBRMaterial(
        baseColorFactor=_rgba(color, alpha), metallicFactor=0.0, roughnessFactor=0.7,
        alphaMode="BLEND" if alpha < 1 else "OPAQUE", doubleSided=True))
    return mesh


def _3d(a) -> np.ndarray:
    """Points or vectors of a 2D or 3D problem as 3D rows (2D: the z = 0 plane)."""
    a = np.atleast_2d(np.asarray(a, float))
    return np.hstack([a, np.zeros((len(a), 3 - a.shape[1]))]) if a.shape[1] < 3 else a


def _along(mesh: trimesh.Trimesh, start, direction) -> trimesh.Trimesh:
    """``mesh`` (built along +z from the origin) turned to ``direction`` and moved to ``start``."""
    T = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], np.asarray(direction, float))
    T[:3, 3] = start
    return mesh.apply_transform(T)


def _arrow(start, vector, radius: float) -> trimesh.Trimesh | None:
    """An arrow from ``start`` along ``vector`` (a shaft and a head of 1/4 of its length)."""
    length = float(np.linalg.norm(vector))
    if length < 1e-12:
        return None
    head = min(0.25 * length, 8 * radius)
    shaft = trimesh.creation.cylinder(radius=radius, height=length - head, sections=12)
    shaft.apply_translation([0, 0, (length - head) / 2])
    tip = trimesh.creation.cone(radius=2.5 * radius, height=head, sections=16)
    tip.apply_translation([0, 0, length - head])
    return _along(trimesh.util.concatenate([shaft, tip]), start, vector)


def _segment(a, b, radius: float) -> trimesh.Trimesh | None:
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    if length < 1e-9:
        return None
    m = trimesh.creation.cylinder(radius=radius, height=length, sections=12)
    m.apply_translation([0, 0, length / 2])
    return _along(m, a, b - a)


class Builder:
    """A scene being drawn: nodes ``<layer>-<item>`` of a ``size`` (m: the object's or robot's
    extent) and what the page says of them (layers, legend)."""

    def __init__(self, size: float, title: str, info: str):
        self.scene = trimesh.Scene()
        self.size = float(size) if size > 0 else 1.0
        self.layers: dict[str, str] = {}  # layer -> checkbox label
        self.legend: list[tuple[str, str]] = []  # (colour, text)
        self.force_unit = "N"  # a search's scene: the config's own "force unit" (README, Units)
        self.meta = {"title": title, "info": info, "eye": [1.1, -1.6, 0.9]}  # the camera's direction from the centre

    def add(self, layer: str, item, geometry, color: str | None = None, alpha: float = 1.0,
            label: str | None = None) -> None:
        """One node of ``layer`` (its checkbox labelled ``label``, the first time); a mesh is painted
        ``color``; None is skipped (a zero-length arrow)."""
        if geometry is None:
            return
        self.layers.setdefault(layer, label or layer)
        if color is not None and isinstance(geometry, trimesh.Trimesh):
            geometry = _painted(geometry, color, alpha)
        name = f"{layer}-{item}"
        self.scene.add_geometry(geometry, node_name=name, geom_name=name)

    def note(self, color: str, text: str) -> None:
        if (color, text) not in self.legend:
            self.legend.append((color, text))

    def points(self, layer: str, item, pts, color: str) -> None:
        pts = _3d(pts)
        if len(pts):
            rgba = np.round(np.array(_rgba(color)) * 255).astype(np.uint8)
            self.add(layer, item, trimesh.PointCloud(pts, colors=np.tile(rgba, (len(pts), 1))))

    def spheres(self, layer: str, pts, color: str, scale: float = 0.025, label: str | None = None) -> None:
        for k, p in enumerate(_3d(pts)):
            self.add(layer, k, trimesh.creation.icosphere(2, radius=scale * self.size).apply_translation(p), color,
                     label=label)

    def cones(self, layer: str, pts, normals, mu, color: str = COLORS["cones"], label: str | None = None) -> None:
        """Friction cones: apex at each contact, axis the outward normal, half-angle atan(mu)."""
        h = 0.22 * self.size
        mu = np.broadcast_to(np.asarray(mu, float), (len(_3d(pts)),))
        for k, (p, n, m) in enumerate(zip(_3d(pts), _3d(normals), mu)):
            c = trimesh.creation.cone(radius=h * m, height=h, sections=32)
            c.apply_transform(trimesh.transformations.rotation_matrix(np.pi, [1, 0, 0]))  # apex at 0, base at z = -h
            self.add(layer, k, _along(c, p, -np.asarray(n) / np.linalg.norm(n)), color, 0.35, label=label)

    def forces(self, pts, forces, what: str = "contact forces at the worst W_R vertex") -> None:
        """Arrows ending at the contacts (the finger pushes), the longest 0.4 of the size."""
        F = _3d(forces)
        top = float(np.linalg.norm(F, axis=1).max()) if len(F) else 0.0
        if not top > 0:
            return
        s = 0.4 * self.size / top
        for k, (p, f) in enumerate(zip(_3d(pts), F)):
            self.add("forces", k, _arrow(p - s * f, s * f, 0.012 * self.size), COLORS["forces"],
                     label=f"forces ({self.force_unit})")
        self.note(COLORS["forces"], f"{what} (largest {top:.4g} {self.force_unit})")

    def frame(self, item, R, p, length: float) -> None:
        """Axes x, y, z (red, green, blue) of the frame (R, p)."""
        R = np.asarray(R, float)
        for k, color in enumerate(AXES):
            self.add("frames", f"{item}{'xyz'[k]}", _arrow(p, length * R[:, k], 0.03 * length), color,
                     label="frames")
        self.note(AXES[0], "frame axes x, y, z: red, green, blue")

    def mesh(self, mesh: trimesh.Trimesh | None, label: str = "object") -> None:
        if mesh is not None:
            self.add("object", 0, trimesh.Trimesh(mesh.vertices, mesh.faces, process=False), COLORS["object"], 0.35)
            self.note(COLORS["object"], label)

    def page(self) -> dict:
        return {**self.meta, "layers": list(self.layers.items()),
                "legend": [{"color": c, "text": t} for c, t in self.legend]}


def _size(*arrays) -> float:
    pts = np.vstack([_3d(a) for a in arrays if a is not None and len(a)])
    return float(np.linalg.norm(pts.max(0) - pts.min(0)))


def _rho(rho, unit: str = "N") -> str:
    """rho in ``unit``: a search's view says "force unit" (the config's own, as its grasp.png does; README,
    Units), a robot's view N (the URDF's SI)."""
    return "rho = -" if rho is None else f"rho = {rho:.6g} {unit}" if isinstance(rho, (int, float)) else f"rho = {rho}"


def _outline(b: Builder, outline) -> None:
    """A 2D object's outline as a tube in the z = 0 plane."""
    V = _3d(outline)
    tubes = [_segment(a, c, 0.004 * b.size) for a, c in zip(V, np.roll(V, -1, axis=0))]
    b.add("object", 0, trimesh.util.concatenate([t for t in tubes if t is not None]), COLORS["object"])
    b.note(COLORS["object"], "object outline (z = 0)")


def search_scene(doc: dict, problem, outline=None, mesh=None) -> Builder:
    """A search result (``doc``: its result.json) on ``problem``: the object (a 3D ``mesh``, else a 2D
    ``outline``), every candidate (black: in a top-K grasp), the optimum's contacts, cones and
    forces, the other top-K grasps (one layer each) and the polished contacts."""
    c = problem.candidates
    b = Builder(_size(c.points, None if mesh is None else mesh.vertices, outline),
                f"{doc['name']}: {doc['status']}, {problem.fingers} fingers, {doc['method']}",
                _rho(doc["rho"], "force unit"))
    b.force_unit = "force unit"
    if mesh is not None:
        b.mesh(mesh)
    elif outline is not None:
        _outline(b, outline)
    if problem.dim == 2:
        b.meta["eye"] = [0.0, -0.35, 1.0]  # from above the plane
    top = doc.get("top") or ([{"rank": 1, "rho": doc["rho"], "contacts": doc["contacts"]}] if doc["contacts"] else [])
    used = np.zeros(c.n, bool)
    used[[i for t in top for i in t["contacts"]]] = True
    b.points("candidates", "other", c.points[~used], COLORS["candidates"])
    b.points("candidates", "in_top", c.points[used], COLORS["in_top"])
    b.note(COLORS["candidates"], f"candidates ({c.n})")
    b.note(COLORS["in_top"], f"candidates in the top {len(top)} grasp(s)" if len(top) > 1 else "chosen candidates")
    if doc["contacts"]:
        idx = list(doc["contacts"])
        b.spheres("contacts", c.points[idx], COLORS["contacts"])
        b.note(COLORS["contacts"], f"contacts {', '.join(map(str, idx))}")
        b.cones("cones", c.points[idx], c.normals[idx], c.mu[idx], label="friction cones")
        b.note(COLORS["cones"], "friction cones, half-angle atan(mu)")
        if doc.get("worst_forces") is not None:
            b.forces(c.points[idx], doc["worst_forces"])
    for k, t in enumerate(top[1:]):
        color, idx = RANKS[k % len(RANKS)], list(t["contacts"])
        label = f"#{t['rank']}: rho = {t['rho']:.4g} {b.force_unit}"
        b.spheres(f"rank{t['rank']}", c.points[idx], color, 0.02, label=label)
        b.note(color, f"grasp {label}, contacts {', '.join(map(str, idx))}")
    ref = doc.get("refined") or {}
    if ref.get("status") == "improved":
        after = np.asarray(ref["contact_points"], float)
        before = c.points[list(ref["contacts"])]
        b.spheres("polished", after, COLORS["polished"], 0.02, label="polished")
        for k, (p, q) in enumerate(zip(_3d(before), _3d(after))):
            b.add("polished", f"move{k}", _segment(p, q, 0.004 * b.size), COLORS["polished"])
        b.note(COLORS["polished"], f"polished contacts (rho {ref['rho_discrete']:.4g} -> {ref['rho']:.4g} "
                                   f"{b.force_unit})")
    return b


def closure_scene(doc: dict, mesh) -> Builder:
    """A closure result: the shape, the contacts, their cones and forces."""
    pts = np.asarray(doc.get("contact_points") or np.zeros((0, 3)), float)
    b = Builder(_size(mesh.vertices, pts), f"{doc['name']}: {doc['status']} ({doc['shape']}, {doc['n_contacts']} "
                f"contacts, {doc['cone']} cones)", f"mu = {doc['mu']:g}")
    b.mesh(mesh, doc["shape"])
    if len(pts):
        b.spheres("contacts", pts, COLORS["contacts"])
        b.note(COLORS["contacts"], f"contacts ({len(pts)})")
        b.cones("cones", pts, doc["contact_normals"], doc["mu"], label="friction cones")
        b.note(COLORS["cones"], "friction cones, half-angle atan(mu)")
        if doc.get("forces") is not None:
            F = np.asarray(doc["forces"], float)
            b.forces(pts, F if F.shape == pts.shape else F.T, "contact forces (total inward normal force 1 N)")
    return b


def _robot(b: Builder, chain, angles, item, faces=()) -> None:
    """The robot at ``angles``: a cylinder along every joint-to-joint segment, the URDF's visual (else
    collision) shapes, the finger faces (m)."""
    poses = chain.fk(angles)
    for j in chain.joints:
        a, c = poses[j.parent][1], poses[j.child][1]
        r = float(np.clip(0.08 * np.linalg.norm(c - a), 0.003, 0.03))
        b.add("robot", f"{item}{j.name}", _segment(a, c, r), COLORS["robot"], label="robot")
    for link, shape in _link_shapes(str(chain.urdf)):
        R, p = poses[link]
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        b.add("robot", f"{item}{link}", shape.copy().apply_transform(T), COLORS["links"], 0.8)
    for k, f in enumerate(faces):
        R, p = poses[f.link]
        V = f.vertices @ R.T + p
        b.add("robot", f"{item}face{k}", trimesh.Trimesh(V, [[0, i, i + 1] for i in range(1, len(V) - 1)]),
              COLORS["faces"])
    b.note(COLORS["robot"], "robot links (joint to joint) and URDF shapes")


@lru_cache(maxsize=8)
def _link_shapes(urdf: str) -> tuple:
    """``(link, mesh in the link frame)`` of every visual shape of the URDF (a link without one: its
    collision shapes); meshes that cannot be read are left out."""
    import yourdfpy

    robot = yourdfpy.URDF.load(urdf, load_meshes=False, build_scene_graph=False,
                               build_collision_scene_graph=False, load_collision_meshes=False).robot
    out = []
    for link in robot.links:
        for part in link.visuals or link.collisions or []:
            g, m = part.geometry, None
            if g.box is not None:
                m = trimesh.creation.box(extents=g.box.size)
            elif g.cylinder is not None:
                m = trimesh.creation.cylinder(radius=g.cylinder.radius, height=g.cylinder.length, sections=24)
            elif g.sphere is not None:
                m = trimesh.creation.icosphere(2, radius=g.sphere.radius)
            elif g.mesh is not None:
                try:
                    m = trimesh.load(Path(urdf).parent / g.mesh.filename.removeprefix("file://"), force="mesh")
                    m.apply_scale(1.0 if g.mesh.scale is None else g.mesh.scale)
                except Exception:  # a missing mesh file: its link is drawn by its segments only
                    m = None
            if m is not None:
                out.append((link.name, m.apply_transform(np.eye(4) if part.origin is None else part.origin)))
    return tuple(out)


def reach_scene(doc: dict, chain) -> Builder:
    """A reach result: the robot at the posture found for (up to) the first 3 targets reached, their
    target frames, and every target coloured by its outcome."""
    answers = doc["answers"]
    T = np.array([a["target"] for a in answers], float).reshape(-1, 3)
    shown = [a for a in answers if a.get("joint_angles")][:3]
    b = Builder(1.0, f"{doc['name']}: {doc['status']}", doc["message"])
    b.meta["grid"] = True
    for k, a in enumerate(shown):
        _robot(b, chain, a["joint_angles"], k)
    for k, a in enumerate(shown):
        b.frame(f"target{k}", np.eye(3), a["target"], 0.1)
    outcomes = np.array([a["outcome"] for a in answers])
    for o in ("reachable", "unreachable", "unknown", "numerical_failure"):
        if (outcomes == o).any():
            b.points("targets", o, T[outcomes == o], COLORS[o])
            b.note(COLORS[o], f"target {o} ({int((outcomes == o).sum())})")
    return b


def grasp_scene(doc: dict, chain, faces, mesh, mu) -> Builder:
    """A grasp result: the robot at the chosen posture, the object (``mesh`` in world coordinates),
    the contacts and their cones (``mu``: the contacts' friction coefficients), the palm frame."""
    ch = doc["chosen"]
    pts = np.asarray(ch["contact_points"], float)
    b = Builder(_size(pts, None if mesh is None else mesh.vertices), f"{doc['name']}: {doc['status']}",
                f"{_rho(doc['rho'])} (rank {ch['rank']})")  # contacts and cones at the object's scale
    _robot(b, chain, ch["joint_angles"], 0, faces)
    b.mesh(mesh)
    b.spheres("contacts", pts, COLORS["contacts"])
    b.note(COLORS["contacts"], f"contacts {', '.join(map(str, ch['contacts']))} (rank {ch['rank']})")
    b.cones("cones", pts, ch["contact_normals"], mu, label="friction cones")
    b.note(COLORS["cones"], "friction cones, half-angle atan(mu)")
    b.frame("palm", ch["palm_rotation"], ch["palm_position"], 0.08)
    _planes(b, chain, ch, doc.get("check") or {})
    b.meta |= {"grid": True, "focus": [b.scene.bounds.mean(0).tolist(),  # the whole robot and object, a 10 % margin
                                       0.55 * float(np.linalg.norm(np.ptp(b.scene.bounds, axis=0)))]}
    return b


def _planes(b: Builder, chain, chosen: dict, check: dict, side: float = 0.03) -> None:
    """The collision certificate's separating planes (a translucent 3 cm square each, at the foot of
    its link element's centre on the plane) and, in the legend, the links nearest the object by the
    independent check (mm)."""
    from ..collision import urdf_collision_shapes

    planes = (chosen.get("collision") or {}).get("planes") or []
    if planes:
        poses = chain.fk(chosen["joint_angles"])
        centre = {ls.name: ls.shape.placed(*poses[ls.link]).ball()[0] for ls in urdf_collision_shapes(chain.urdf)}
        for k, pl in enumerate(planes):
            a, off = np.asarray(pl["normal"], float), float(pl["offset"])
            origin = centre.get(pl["element"], poses[pl["element"].split("#")[0]][1])
            foot = origin - (a @ origin - off) * a
            square = _along(trimesh.creation.box([side, side, 2e-4]), foot, a)
            b.add("planes", k, square, COLORS["planes"], 0.3, label="separating planes (collision certificate)")
        scene = sum(str(pl["body"]).startswith(("piece", "obstacle")) for pl in planes)
        b.note(COLORS["planes"], f"{len(planes)} separating planes, one per close pair: {scene} of a link and the "
               f"object or an obstacle, {len(planes) - scene} of two links")
    links = ((check.get("collision") or {}).get("links")) or {}
    near = sorted((v["distance"], k) for k, v in links.items()
                  if v.get("distance") is not None and not v.get("fingertip"))[:4]
    if near:
        b.note(COLORS["links"], "least clearance of the links other than the fingertips (real mesh): " +
               ", ".join(f"{k} {1e3 * d:.1f} mm" for d, k in near))


def _weakest(v: dict) -> tuple:
    """The order of a physics view's vertices: slipped first, then the smallest largest holding scale
    (when bisected), then the largest disagreement of MuJoCo's forces with ours."""
    scale = v["largest_scale"]
    return v["held"], np.inf if scale is None else scale, -(v["force_error"] or 0.0)


def physics_scene(doc: dict, plan, length: float) -> Builder:
    """``rexfs simulate``'s view (``doc``: its ``physics.json``; ``plan``: the simulated
    :class:`rexfs.physics.simulate.Plan`, whose lengths are ``length`` m, origin W_R's moment origin):
    the object, the contacts and their friction cones (nominal mu), and one layer for each of the
    :data:`PHYSICS_SHOWN` weakest W_R vertices (:func:`_weakest`): the force each contact applies to
    the object as we planned it (Subproblem 2, eq. 8) and as MuJoCo's contact solver reported it at
    the end of the hold, both pushes ending at the contact, on one scale (N; a lost contact has no
    MuJoCo arrow). Only the weakest vertex's layer starts checked."""
    pts = plan.points * length
    mesh = None if plan.mesh is None else plan.mesh.copy().apply_scale(length)
    shown = sorted(doc["per_vertex"], key=_weakest)[:PHYSICS_SHOWN]
    b = Builder(_size(pts, None if mesh is None else mesh.vertices),
                f"{doc['name']}: MuJoCo {doc['status']}, contacts {', '.join(map(str, doc['contacts']))}",
                f"{doc['held']}/{doc['vertices']} W_R vertices held; planned rho = {doc['rho_planned']:.4g} N; "
                f"lengths in m from W_R's origin")
    b.mesh(mesh)
    b.spheres("contacts", pts, COLORS["contacts"])
    b.note(COLORS["contacts"], f"contacts {', '.join(map(str, doc['contacts']))}, MuJoCo collides each with: "
           f"{', '.join(doc['collision'])} (the convex hull, or a pad tangent at the contact)")
    b.cones("cones", pts, plan.normals, plan.mu, label="friction cones")
    b.note(COLORS["cones"], "friction cones, half-angle atan(mu)")
    F = {key: [np.asarray(v[key], float) for v in shown] for key in ("planned_forces", "mujoco_forces")}
    top = max(float(np.linalg.norm(f, axis=1).max()) for fs in F.values() for f in fs)
    s = 0.4 * b.size / top if top > 0 else 0.0
    for k, v in enumerate(shown):
        j, state = v["vertex"], "held" if v["held"] else "slipped"
        err = "" if v["force_error"] is None else f", |MuJoCo - ours| <= {v['force_error'] * doc['rho_planned']:.3g} N"
        lost = int((~np.any(F["mujoco_forces"][k], axis=1)).sum())
        err += f", {lost} contact(s) lost" if lost else ""
        label = f"W_R vertex {j}{' (weakest)' if k == 0 else ''}: {state}{err}"
        for i, (p, ours, theirs) in enumerate(zip(pts, F["planned_forces"][k], F["mujoco_forces"][k])):
            b.add(f"vertex{j}", f"planned{i}", _arrow(p - s * ours, s * ours, 0.02 * b.size), COLORS["planned"], 0.45,
                  label=label)
            b.add(f"vertex{j}", f"mujoco{i}", _arrow(p - s * theirs, s * theirs, 0.008 * b.size), COLORS["mujoco"],
                  label=label)
    b.note(COLORS["planned"], f"our planned contact forces (Subproblem 2), N; longest arrow {top:.4g} N")
    b.note(COLORS["mujoco"], "MuJoCo's contact forces at the end of the hold, N (same scale)")
    b.meta["off"] = [f"vertex{v['vertex']}" for v in shown[1:]]
    return b


@lru_cache(maxsize=1)
def _modules() -> dict:
    """The import map: the vendored modules as ``data:`` URLs (GLTFLoader's one relative import
    renamed to its bare specifier)."""
    def url(text):
        return "data:text/javascript;base64," + base64.b64encode(text.encode()).decode()

    read = lambda name: (STATIC / name).read_text(encoding="utf-8")  # noqa: E731
    loader = read("GLTFLoader.js").replace("'../utils/BufferGeometryUtils.js'",
                                           "'three/addons/utils/BufferGeometryUtils.js'")
    return {"three": url(read("three.module.min.js")),
            "three/addons/controls/OrbitControls.js": url(read("OrbitControls.js")),
            "three/addons/loaders/GLTFLoader.js": url(loader),
            "three/addons/utils/BufferGeometryUtils.js": url(read("BufferGeometryUtils.js"))}


_CSP = ("default-src 'none'; script-src 'unsafe-inline' data:; style-src 'unsafe-inline'; "
        "img-src data: blob:; connect-src data: blob:")

_STYLE = """
html, body { margin: 0; height: 100%; overflow: hidden; font: 13px/1.35 system-ui, sans-serif; background: #fff; }
#panel { position: absolute; top: 8px; left: 8px; max-width: 360px; padding: 8px 10px;
         background: rgba(255,255,255,.88);
         border: 1px solid #ccc; border-radius: 6px; }
#panel h1 { font-size: 14px; margin: 0 0 2px; } #info { font-weight: 600; margin-bottom: 6px; }
.row { display: flex; align-items: center; gap: 6px; margin: 2px 0; }
.sw { width: 12px; height: 12px; border-radius: 2px; flex: none; border: 1px solid #0003; }
#help { color: #666; font-size: 11px; margin-top: 6px; } #err { color: #b00; }
"""

_SCRIPT = """
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
const body = document.body;
const fail = (e) => { body.dataset.error = String(e); document.getElementById('err').textContent = String(e); };
window.addEventListener('error', (e) => fail(e.message));
try {
  const meta = JSON.parse(document.getElementById('meta').textContent);
  document.getElementById('title').textContent = meta.title;
  document.getElementById('info').textContent = meta.info;
  const legend = document.getElementById('legend');
  for (const l of meta.legend) {
    legend.insertAdjacentHTML('beforeend', '<div class="row"><span class="sw"></span><span></span></div>');
    legend.lastChild.firstChild.style.background = l.color; legend.lastChild.lastChild.textContent = l.text;
  }
  const raw = atob(document.getElementById('glb').textContent.trim());
  const glb = new Uint8Array(raw.length);
  for (let i = 0; i < raw.length; i++) glb[i] = raw.charCodeAt(i);
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio);
  renderer.setSize(window.innerWidth, window.innerHeight);
  body.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xffffff);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x999999, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  const camera = new THREE.PerspectiveCamera(40, window.innerWidth / window.innerHeight, 1e-4, 1e4);
  camera.up.set(0, 0, 1);  // the results' z is up
  camera.add(sun); sun.position.set(1, 2, 3); scene.add(camera);
  const controls = new OrbitControls(camera, renderer.domElement);
  const draw = () => renderer.render(scene, camera);
  const fit = () => {  // the scene's centre in the middle of what the panel leaves free
    const w = window.innerWidth, h = window.innerHeight, free = document.getElementById('panel').offsetWidth + 16;
    camera.aspect = w / h;
    if (free < w / 2) camera.setViewOffset(w, h, -free / 2, 0, w, h); else camera.clearViewOffset();
    camera.updateProjectionMatrix(); renderer.setSize(w, h);
  };
  controls.addEventListener('change', draw);
  window.addEventListener('resize', () => { fit(); draw(); });
  new GLTFLoader().parse(glb.buffer, '', (gltf) => {
    const root = gltf.scene;
    scene.add(root);
    const byLayer = {}, names = {};
    root.traverse((o) => {
      const layer = o.name.split('-')[0];
      if (!o.name.includes('-') || !(layer in meta.layerSet)) return;
      (byLayer[layer] ??= []).push(o);
      (names[layer] ??= new Set()).add(o.name);
      // the translucent object writes no depth and everything else is drawn after it, unveiled
      if (o.material && layer === 'object') o.material.depthWrite = !o.material.transparent;
      else if (o.material && !o.material.transparent) { o.material.transparent = true; o.renderOrder = 2; }
      if (o.isPoints) Object.assign(o.material, { size: 6, sizeAttenuation: false });
    });
    const count = (l) => (names[l] ? names[l].size : 0);
    let cands = 0;
    for (const o of byLayer.candidates || []) if (o.isPoints) cands += o.geometry.attributes.position.count;
    body.dataset.contacts = count('contacts'); body.dataset.cones = count('cones'); body.dataset.candidates = cands;
    body.dataset.layers = JSON.stringify(Object.fromEntries(meta.layers.map(([l]) => [l, count(l)])));
    const off = new Set(meta.off || []);
    const layers = document.getElementById('layers');
    for (const [layer, label] of meta.layers) {
      layers.insertAdjacentHTML('beforeend', '<label class="row"><input type="checkbox" checked><span></span></label>');
      const box = layers.lastChild.firstChild;
      box.dataset.layer = layer; layers.lastChild.lastChild.textContent = label;
      const show = () => { for (const o of byLayer[layer] || []) o.visible = box.checked; };
      box.checked = !off.has(layer); show();
      box.addEventListener('change', () => { show(); draw(); });
    }
    const box = new THREE.Box3().setFromObject(root);
    const c = meta.focus ? new THREE.Vector3(...meta.focus[0]) : box.getCenter(new THREE.Vector3());
    const r = meta.focus ? meta.focus[1] : Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1e-6);
    if (meta.grid) {  // the floor z = 0, in 0.1 m squares
      const n = 2 * Math.ceil(Math.max(...box.max.toArray().map(Math.abs), ...box.min.toArray().map(Math.abs)) * 10);
      const grid = new THREE.GridHelper(n / 10, n, 0xbbbbbb, 0xdddddd);
      grid.rotation.x = Math.PI / 2; scene.add(grid);
    }
    controls.target.copy(c);
    const eye = new THREE.Vector3(...meta.eye).normalize();
    camera.position.copy(c).add(eye.multiplyScalar(r / Math.sin(20 * Math.PI / 180)));  // r fills the 40 degrees
    camera.near = r / 100; camera.far = r * 100; fit();
    controls.update(); draw();
    body.dataset.ready = '1';
  }, fail);
} catch (e) { fail(e); }
"""


def page_html(glb: bytes, page: dict) -> str:
    """The self-contained ``view.html`` of a scene (``glb``) and what its page says (``page``)."""
    meta = {**page, "layerSet": {layer: 1 for layer, _ in page["layers"]}}
    esc = lambda s: s.replace("</", "<\\/")  # noqa: E731  (JSON inside <script>)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{_CSP}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(page['title'])}</title>
<style>{_STYLE}</style>
<script type="importmap">{json.dumps({"imports": _modules()})}</script>
</head><body data-ready="0">
<div id="panel"><h1 id="title"></h1><div id="info"></div><div id="legend"></div><div id="layers"></div>
<div id="help">drag: rotate, wheel: zoom, right drag: pan (three.js r160, offline)</div><div id="err"></div></div>
<script type="application/json" id="meta">{esc(json.dumps(meta))}</script>
<script type="application/octet-stream" id="glb">{base64.b64encode(glb).decode()}</script>
<script type="module">{_SCRIPT}</script>
</body></html>
"""


def add_view(result, out_dir: Path, build: Callable[[dict], Builder], files: dict = VIEW_FILES) -> None:
    """Write the scene and the page of ``result`` (``build(result.to_dict())``) into ``out_dir`` --
    ``files``: their ``result.files`` keys and names, ``scene.glb`` and ``view.html`` by default --
    and name them in ``result.files``; guarded like a plot: a failure is noted in
    ``result.plot_error`` and the result stands."""
    try:
        b = build(result.to_dict())
        glb = b.scene.export(file_type="glb")
        page = page_html(glb, b.page())
        scene, view = files.values()
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / scene).write_bytes(glb)
        write_text_atomic(out_dir / view, page)
    except Exception as exc:  # report, do not fail the run
        result.plot_error = "; ".join(filter(None, [result.plot_error, f"view failed: {exc}"]))
        return
    result.files.update(files)


# what `rexfs view` serves: a result folder's own files, to this machine only
_LOCAL_HOSTS = ("127.0.0.1", "localhost", "[::1]")
_TYPES = {".html": "text/html; charset=utf-8", ".glb": "model/gltf-binary", ".js": "text/javascript; charset=utf-8",
          ".png": "image/png", ".json": "application/json"}
_PCHAR = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-._~!$&'()*+,;=:@%/")
_HEX = frozenset("0123456789abcdefABCDEF")


class _Refused(Exception):
    """A request :func:`serve` answers with the HTTP status ``status`` and nothing else."""

    def __init__(self, status: int):
        super().__init__(status)
        self.status = status


def _request_parts(target: str) -> list[str]:
    """The percent-decoded segments of an origin-form request target ``/a/b?query`` (the query is
    ignored; ``/`` gives ``[]``). Raises :class:`_Refused` with 400 for a malformed target (not
    starting with ``/``, a character outside RFC 3986's ``pchar``, a bad escape, an encoded ``/``,
    ``\\`` or control character, invalid UTF-8) and 404 for an empty, ``.`` or ``..`` segment."""
    from urllib.parse import unquote_to_bytes

    path = target.split("?", 1)[0]
    if not path.startswith("/") or not _PCHAR.issuperset(path):
        raise _Refused(400)
    for escape in path.split("%")[1:]:  # two hex digits, not a control character, DEL, / or \
        code = escape[:2]
        if len(code) < 2 or not _HEX.issuperset(code) or int(code, 16) < 0x20 or code.lower() in ("7f", "2f", "5c"):
            raise _Refused(400)
    try:
        decoded = unquote_to_bytes(path).decode("utf-8")
    except UnicodeDecodeError:
        raise _Refused(400) from None
    parts = decoded.split("/")[1:]
    if parts == [""]:
        return []
    if any(p in ("", ".", "..") for p in parts):
        raise _Refused(404)
    return parts


def _open_regular(root: str, parts: list[str]):
    """The binary file ``root/parts...`` opened, and its ``os.stat_result``, when it is a regular
    file reached without a symbolic link (``root`` itself is resolved; none of ``parts`` is, nor
    the file) that resolves inside ``root``; else raises :class:`_Refused` with 404."""
    import stat

    path, st = root, None
    try:
        for part in parts:
            path = os.path.join(path, part)
            st = os.lstat(path)
            if stat.S_ISLNK(st.st_mode):
                raise _Refused(404)
        if st is None or not stat.S_ISREG(st.st_mode) or os.path.realpath(path) != path \
                or os.path.commonpath([root, path]) != root:
            raise _Refused(404)
        flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
        f = open(os.open(path, flags), "rb")  # O_NONBLOCK: a FIFO put in its place does not hang the thread
    except (OSError, ValueError):
        raise _Refused(404) from None
    opened = os.fstat(f.fileno())
    if (opened.st_dev, opened.st_ino) != (st.st_dev, st.st_ino):  # replaced since it was checked
        f.close()
        raise _Refused(404)
    return f, opened


def serve(folder: Path):
    """Serve ``folder`` on 127.0.0.1 at a free port, in a daemon thread (for a browser that cannot
    open ``file://`` pages, e.g. a sandboxed one, or through an SSH tunnel that keeps the port
    number); returns the running ``ThreadingHTTPServer`` (``server_address``; ``shutdown()`` stops
    it, ``server_close()`` frees the port). Requests are not logged.

    Only GET and HEAD of a regular file inside ``folder`` (resolved), reached through no symbolic
    link, with a Host header of ``127.0.0.1``, ``localhost`` or ``[::1]`` and this port (anything
    else, e.g. a DNS-rebound page, is 421): ``/`` is ``folder``'s ``view.html``; a directory, a
    link, ``.``/``..`` segments or anything else is 404, a malformed path 400; no listings."""
    import shutil
    import sys
    import threading
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
    from mimetypes import guess_type

    root = os.fspath(Path(folder).resolve(strict=True))

    class ViewRequest(BaseHTTPRequestHandler):
        def do_GET(self):
            self.answer(with_body=True)

        def do_HEAD(self):
            self.answer(with_body=False)

        def answer(self, with_body: bool):
            port = self.server.server_address[1]
            try:
                hosts = self.headers.get_all("Host", [])
                if len(hosts) != 1 or hosts[0].lower() not in {f"{name}:{port}" for name in _LOCAL_HOSTS}:
                    raise _Refused(421)
                parts = _request_parts(self.path) or [VIEW]
                f, st = _open_regular(root, parts)
            except _Refused as r:
                self.send_error(r.status)
                return
            with f:
                suffix = os.path.splitext(parts[-1])[1].lower()
                self.send_response(200)
                self.send_header("Content-Type", _TYPES.get(suffix) or guess_type(parts[-1])[0]
                                 or "application/octet-stream")
                self.send_header("Content-Length", str(st.st_size))
                self.send_header("X-Content-Type-Options", "nosniff")
                self.end_headers()
                if with_body:
                    shutil.copyfileobj(f, self.wfile)

        def log_message(self, *args):
            pass

    class ViewServer(ThreadingHTTPServer):
        def handle_error(self, request, client_address):
            if not isinstance(sys.exc_info()[1], ConnectionError):  # a closed browser tab is no error
                super().handle_error(request, client_address)

    server = ViewServer(("127.0.0.1", 0), ViewRequest)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server
