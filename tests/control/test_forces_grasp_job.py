"""``rexfs.forces`` on a grasp job's result (the robot pipeline, :func:`rexfs.control.force_qp.grasp_job`):
the in-memory result, its run folder and its ``result.json`` give the same forces; placed in the world
by the recorded object pose they balance each W_R vertex by an independent sum of forces and moments
about the world position of W_R's origin, and lie in the friction cones of the world contact normals
``result.json`` records; a polished grasp's recorded points are used; a forged point or pose and a
result without a chosen grasp are refused, naming the field."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import rexfs
from rexfs import InputError
from rexfs.robots.pipeline import run_grasp
from rexfs.spatial import axis_angle

ROOT = Path(__file__).resolve().parents[2]
MU = 0.5


@pytest.fixture(scope="module")
def grasp(tmp_path_factory):
    """The bundled cylinder pipeline, smaller (120 candidates, the top 3, one palm pose per assignment),
    the cylinder turned 30 degrees about z and W_R's moments about a point 2 cm above its centre."""
    d = tmp_path_factory.mktemp("grasp")
    text = (ROOT / "configs/robot/cylinder_grasp.toml").read_text()
    for old, new in (("count = 240", "count = 120"), ("top = 10 ", "top = 3 "),
                     ("hand_attempts = 3", "hand_attempts = 1\nrestarts = 2\nobject_rpy = [0.0, 0.0, 30.0]"),
                     ('type = "vertices"', 'type = "vertices"\norigin = [0.0, 0.0, 0.02]')):
        assert old in text
        text = text.replace(old, new)
    doc = tomllib.loads(text + "\n[output]\nplot = false\n")
    run = run_grasp(doc, str(d / "g.toml"), d / "run", "cylinder")
    assert run.status == "reachable" and run.chosen["polished"] is None
    return run, d / "run"


def _world_check(doc: dict, sol, w) -> None:
    """The forces (object frame) placed by the pose: sum f = -R w_f, sum (p - c) x f = -R w_m with
    c = R o + x the world position of W_R's origin o; each inside its exact cone about the recorded
    world normal."""
    R, x = np.array(doc["object_pose"]["rotation"]), np.array(doc["object_pose"]["position"])
    P, N = np.array(doc["chosen"]["contact_points"]), np.array(doc["chosen"]["contact_normals"])
    f = sol.forces @ R.T
    c = R @ np.array(doc["config"]["document"]["task"]["origin"]) + x
    assert np.abs(f.sum(0) + R @ w[:3]).max() <= 1e-6 * np.abs(w).max()
    assert np.abs(np.cross(P - c, f).sum(0) + R @ w[3:]).max() <= 1e-6 * np.abs(w).max()
    fn = -np.einsum("md,md->m", f, N)  # the fingers push along -n
    ft = np.linalg.norm(f + fn[:, None] * N, axis=1)
    assert (fn > 0).all() and (ft <= MU * fn * (1 + 1e-6)).all()


def test_a_grasp_result_gives_forces_that_balance_its_wrenches_in_the_world(grasp):
    run, folder = grasp
    doc = json.loads((folder / "result.json").read_text())
    for w in np.array(doc["config"]["document"]["task"]["vertices"], float):
        sol = rexfs.forces(folder, w)
        assert sol.status == "optimal"
        _world_check(doc, sol, w)
        for source in (run, folder / "result.json", str(folder)):
            assert np.array_equal(rexfs.forces(source, w).forces, sol.forces)
    assert rexfs.ForceController(run).solve(w).value == pytest.approx(sol.value, rel=1e-6)


def test_a_polished_grasp_uses_the_points_the_fingers_touch(grasp, tmp_path):
    """The chosen contacts turned 10 degrees about the cylinder's axis (still on its side), as polished."""
    _, folder = grasp
    doc = json.loads((folder / "result.json").read_text())
    R, x = np.array(doc["object_pose"]["rotation"]), np.array(doc["object_pose"]["position"])
    T = axis_angle(R[:, 2], np.radians(10))
    ch = doc["chosen"]
    ch["contact_points"] = ((np.array(ch["contact_points"]) - x) @ T.T + x).tolist()
    ch["contact_normals"] = (np.array(ch["contact_normals"]) @ T.T).tolist()
    ch["polished"] = {"rho_discrete": ch["rho"], "rho": ch["rho"], "moved": [0.006] * 3}
    (tmp_path / "result.json").write_text(json.dumps(doc))
    w = np.array(doc["config"]["document"]["task"]["vertices"][1], float)
    sol = rexfs.forces(tmp_path, w)
    assert sol.status == "optimal"
    _world_check(doc, sol, w)
    assert not np.allclose(sol.forces, rexfs.forces(folder, w).forces, atol=1e-3)


@pytest.mark.parametrize("field, forge", [
    ("chosen.contact_points", lambda d: d["chosen"]["contact_points"][0].__setitem__(2, 0.1)),
    ("object_pose.position", lambda d: d["object_pose"]["position"].__setitem__(0, 0.6)),
    ("chosen", lambda d: d.update(status="unreachable", chosen=None)),
    ("config", lambda d: d.pop("config")),
])
def test_a_forged_grasp_result_is_refused_naming_the_field(grasp, tmp_path, field, forge):
    _, folder = grasp
    doc = json.loads((folder / "result.json").read_text())
    forge(doc)
    (tmp_path / "result.json").write_text(json.dumps(doc))
    with pytest.raises(InputError) as e:
        rexfs.forces(tmp_path, [0, 0, -2.94, 0, 0, 0])
    assert str(e.value).startswith(f"{tmp_path / 'result.json'}: {field}: ")
