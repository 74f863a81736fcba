"""An independent check of a posture against the object's *real* mesh and the table, by libraries we
did not write: pinocchio builds its own model and collision geometry from the URDF (its parser, its
meshes as coal BVH models, not our hulls) and coal measures each link's distance to the object's
mesh (a BVH of its triangles) and to the table; trimesh's signed distance measures how deep each
link's collision geometry reaches inside the mesh (points on and inside every element, positive
inside; an element that does not cross a watertight mesh's surface and has a point outside is
wholly outside, at coal's distance). It is the ``check.collision`` block of a grasp's ``result.json``.

``ok``: no link other than a fingertip deeper than ``PENETRATION_TOL`` inside the mesh, no
fingertip deeper than its ``tip_depth``, and every link not mounted on the table above it.
"""

from __future__ import annotations

import numpy as np

from .scene import Rules, Scene, mounted_links, tip_links

__all__ = ["LIBRARY", "PENETRATION_TOL", "SAMPLES", "check_collisions"]

LIBRARY = "pinocchio + coal, trimesh"
PENETRATION_TOL = 1e-3  # m: the deepest any link other than a fingertip may reach inside the mesh
SAMPLES = 400           # points per collision element (its surface and its inside)


def _element_points(geometry, seed: int = 0) -> np.ndarray:
    """Points on and inside one coal collision geometry (its own frame)."""
    import coal
    import trimesh

    if isinstance(geometry, coal.Sphere):
        m = trimesh.creation.icosphere(2, geometry.radius)
    elif isinstance(geometry, coal.Box):
        m = trimesh.creation.box(2 * np.asarray(geometry.halfSide))
    elif isinstance(geometry, coal.Capsule):
        m = trimesh.creation.capsule(2 * geometry.halfLength, geometry.radius)
    elif isinstance(geometry, coal.Cylinder):
        m = trimesh.creation.cylinder(geometry.radius, 2 * geometry.halfLength)
    else:  # a mesh, as pinocchio loaded it (its own triangles, not a hull)
        faces = [[t[0], t[1], t[2]] for t in map(geometry.tri_indices, range(geometry.num_tris))]
        m = trimesh.Trimesh(np.asarray(geometry.vertices(), float), np.array(faces, np.int64).reshape(-1, 3))
        if len(m.faces) == 0:
            return np.asarray(m.vertices)
    rng = np.random.default_rng(seed)
    surface = m.sample(SAMPLES // 2, seed=seed) if hasattr(m, "sample") else m.vertices
    lo, hi = m.bounds
    inside = rng.uniform(lo, hi, size=(4 * SAMPLES, 3))
    inside = inside[m.contains(inside)][: SAMPLES // 2] if m.is_watertight else np.zeros((0, 3))
    return np.vstack([m.vertices, surface, inside])


def _one_point(geometry, M) -> np.ndarray:
    """A point of a placed coal geometry (world): a primitive's centre, a mesh's first vertex."""
    import coal

    if isinstance(geometry, (coal.Sphere, coal.Box, coal.Capsule, coal.Cylinder)):
        return np.asarray(M.translation, float)
    return M.rotation @ np.asarray(geometry.vertices(), float)[0] + M.translation


def check_collisions(urdf, angles: dict, scene: Scene, rules: Rules, chain) -> dict:
    """The ``check.collision`` block (module docstring) of the posture ``angles`` (joint name -> value)."""
    import coal
    import pinocchio as pin
    import trimesh

    from ..robots.check import _configuration

    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    gm = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.COLLISION)
    gd = pin.GeometryData(gm)
    q = _configuration(model, {**angles, **{j.name: chain.mimicked(j, angles) for j in chain.joints
                                            if j.mimic is not None}})
    pin.updateGeometryPlacements(model, data, gm, gd, q)
    mesh = scene.mesh
    bvh = None
    if mesh is not None:
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(len(mesh.faces), len(mesh.vertices))
        bvh.addVertices(np.asarray(mesh.vertices, float))
        bvh.addTriangles(np.asarray(mesh.faces, np.int64))
        bvh.endModel()
    watertight = mesh is not None and mesh.is_watertight
    tips = set(tip_links(chain, rules.tips, {model.frames[go.parentFrame].name for go in gm.geometryObjects},
                         rules.tip_body))
    mounted = set(mounted_links(chain))
    links, deepest, deepest_tip, table_min = {}, -np.inf, -np.inf, np.inf
    where, where_tip = None, None
    identity = coal.Transform3s()
    for k, go in enumerate(gm.geometryObjects):
        link = model.frames[go.parentFrame].name
        M = gd.oMg[k]
        T = coal.Transform3s(M.rotation, M.translation)
        entry = links.setdefault(link, {"distance": np.inf, "depth": -np.inf, "fingertip": link in tips})
        if bvh is not None:
            res = coal.DistanceResult()
            gap = float(coal.distance(go.geometry, T, bvh, identity, coal.DistanceRequest(), res))
            entry["distance"] = min(entry["distance"], gap)
            if gap > 0 and watertight and not mesh.contains(_one_point(go.geometry, M)[None])[0]:
                depth = -gap  # off the surface with a point outside: the whole element is outside
            else:
                pts = _element_points(go.geometry, seed=k) @ M.rotation.T + M.translation
                depth = float(trimesh.proximity.signed_distance(mesh, pts).max()) if len(pts) else -np.inf
            entry["depth"] = max(entry["depth"], depth)
        if scene.table is not None and link not in mounted:
            res = coal.DistanceResult()
            half = coal.Halfspace(np.asarray(scene.table.normal, float), float(scene.table.height))
            g = float(coal.distance(go.geometry, T, half, identity, coal.DistanceRequest(), res))
            entry["table"] = min(entry.get("table", np.inf), g)
            table_min = min(table_min, g)
    for link, e in links.items():
        if e["fingertip"] and e["depth"] > deepest_tip:
            deepest_tip, where_tip = e["depth"], link
        elif not e["fingertip"] and e["depth"] > deepest:
            deepest, where = e["depth"], link
    ok = ((deepest <= PENETRATION_TOL) and (deepest_tip <= rules.tip_depth + 1e-9)
          and (table_min >= -1e-9))
    fmt = lambda v: None if not np.isfinite(v) else float(v)  # noqa: E731
    msg = ("no link inside the object or the table" if ok else
           "; ".join(m for m in (
               f"{where} {deepest * 1e3:.2f} mm inside the object" if deepest > PENETRATION_TOL else "",
               f"fingertip {where_tip} {deepest_tip * 1e3:.2f} mm inside (bound {rules.tip_depth * 1e3:g} mm)"
               if deepest_tip > rules.tip_depth + 1e-9 else "",
               f"{-table_min * 1e3:.2f} mm inside the table" if table_min < -1e-9 else "") if m))
    return {"library": LIBRARY, "version": pin.__version__, "ok": bool(ok), "message": msg,
            "deepest_penetration": fmt(max(deepest, 0.0) if np.isfinite(deepest) else deepest),
            "deepest_link": where, "deepest_fingertip_penetration": fmt(max(deepest_tip, 0.0)
                                                                        if np.isfinite(deepest_tip) else deepest_tip),
            "deepest_fingertip": where_tip, "penetration_tolerance": PENETRATION_TOL,
            "tip_depth": rules.tip_depth, "table_clearance": fmt(table_min),
            "links": {k: {"distance": fmt(v["distance"]), "depth": fmt(v["depth"]), "fingertip": v["fingertip"],
                          **({"table": fmt(v["table"])} if "table" in v else {})} for k, v in links.items()}}
