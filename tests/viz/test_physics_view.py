"""``rexfs simulate``'s interactive view (``physics.html``, :func:`rexfs.viz.scene.physics_scene`) in a
real headless browser: it loads offline, shows the object, the contacts, their cones and one layer per
W_R vertex shown (the weakest one checked), each with our planned force and MuJoCo's at every contact;
the arrows in ``physics.glb`` end at the contact points of ``result.json`` and point along the forces
``physics.json`` records; the search's own view is left as it was.

``REXFS_SCREENS=DIR`` saves the screenshot there (as tests/viz/test_views.py does)."""

from __future__ import annotations

import json
import tomllib
from types import SimpleNamespace

import numpy as np
import test_views
import trimesh

from rexfs.cli import main
from rexfs.viz.scene import PHYSICS_SHOWN, physics_scene

browser = test_views.browser  # the same headless chromium (module fixture)

# the paper prism on a coarse grid, two vertices of eq. (12)'s box (as tests/physics/)
PRISM = """
name = "prism_physics"
[object]
type = "paper_prism"
[sampling]
cells = [3, 1]
[task]
vertices = [[0.16, 0.16, 0.16, 0.12, 0.12, 0.12], [-0.16, 0.16, -0.16, 0.12, -0.12, 0.12]]
[grasp]
fingers = 3
mu = 0.3
"""


def test_physics_view_shows_our_forces_next_to_mujocos(browser, tmp_path):
    doc = test_views._run(PRISM, tmp_path / "run", tmp_path)
    out = tmp_path / "run"
    search_view = {f: (out / f).read_bytes() for f in ("scene.glb", "view.html")}
    assert main(["simulate", str(out), "--no-bisection", "--quiet"]) == 0
    phys = json.loads((out / "physics.json").read_text())
    assert phys["files"]["physics_view"] == "physics.html" and phys["files"]["physics_scene"] == "physics.glb"
    assert {f: (out / f).read_bytes() for f in search_view} == search_view  # the search's view is untouched
    assert json.loads((out / "result.json").read_text())["files"] == doc["files"]

    m, V = len(doc["contacts"]), phys["per_vertex"]
    seen = test_views._look(browser, out, "physics_prism", page="physics.html")
    assert seen["contacts"] == seen["cones"] == str(m) and seen["candidates"] == "0"
    # all held, no bisection: the weakest first is the largest disagreement of MuJoCo's forces with ours
    vertices = [f"vertex{v['vertex']}" for v in sorted(V, key=lambda v: -v["force_error"])]
    assert seen["layers"] == ["object", "contacts", "cones", *vertices] and len(V) == 2 <= PHYSICS_SHOWN
    assert all(seen["nodes"][layer] == 2 * m for layer in vertices)  # ours and MuJoCo's at every contact
    boxes = {b.get_attribute("data-layer"): b for b in browser.find_elements("css selector", "input[data-layer]")}
    assert [layer for layer in vertices if boxes[layer].is_selected()] == vertices[:1]
    legend = " | ".join(e.text for e in browser.find_elements("css selector", "#legend .row"))
    assert "our planned contact forces" in legend and "MuJoCo's contact forces" in legend and " N" in legend
    before = browser.get_screenshot_as_png()
    boxes[vertices[1]].click()  # the other vertex's arrows switched on
    assert browser.get_screenshot_as_png() != before

    # the arrows: the tip at the contact (result.json's points, from W_R's origin), along the force
    origin = np.array(tomllib.loads((out / "config.toml").read_text())["task"].get("origin", [0, 0, 0]), float)
    points = np.array(doc["contact_points"]) - origin
    scene = trimesh.load(out / "physics.glb")
    lengths = {}
    for v in V:
        for kind, key in (("planned", "planned_forces"), ("mujoco", "mujoco_forces")):
            for i, (p, f) in enumerate(zip(points, np.array(v[key]))):
                arrow = scene.geometry[f"vertex{v['vertex']}-{kind}{i}"]
                axis = arrow.vertices.mean(axis=0) - p  # the arrow is symmetric about its axis
                assert np.linalg.norm(arrow.vertices - p, axis=1).min() < 1e-6  # the head's apex
                assert np.allclose(axis / np.linalg.norm(axis), -f / np.linalg.norm(f), atol=1e-6)
                lengths[kind, v["vertex"], i] = ((arrow.vertices - p) @ -f).max() / np.linalg.norm(f) ** 2
    scale = np.array(list(lengths.values()))  # one scale for every arrow: drawn length / force
    assert np.allclose(scale, scale[0], rtol=1e-6)


def test_the_weakest_vertices_come_first():
    """Slipped first, then the smallest largest holding scale, then the largest force disagreement;
    only the weakest starts checked."""
    f = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]
    rows = [(0, True, 0.9, 1e-3), (1, False, 0.0, None), (2, True, 0.5, 1e-6), (3, True, 0.9, 1e-2),
            (4, True, 2.0, 0.0), (5, True, 1.5, 0.0)]
    doc = {"name": "x", "status": "slipped", "contacts": [3, 7], "collision": ["pad", "pad"], "held": 5,
           "vertices": len(rows), "rho_planned": 1.0,
           "per_vertex": [{"vertex": j, "held": h, "largest_scale": s, "force_error": e, "planned_forces": f,
                           "mujoco_forces": [[0.0, 0.0, 0.0], f[1]] if not h else f} for j, h, s, e in rows]}
    plan = SimpleNamespace(points=np.array([[0.0, 0.0, -1.0], [0.0, -1.0, 0.0]]), normals=np.array(
        [[0.0, 0.0, -1.0], [0.0, -1.0, 0.0]]), mu=np.array([0.5, 0.5]), mesh=None)
    b = physics_scene(doc, plan, 2.0)
    shown = [layer for layer in b.layers if layer.startswith("vertex")]
    assert shown == ["vertex1", "vertex2", "vertex3", "vertex0"][:PHYSICS_SHOWN]
    assert b.meta["off"] == shown[1:]
    assert "slipped" in b.layers["vertex1"] and "1 contact(s) lost" in b.layers["vertex1"]
    assert "vertex1-mujoco0" not in b.scene.geometry and "vertex1-planned0" in b.scene.geometry
