""":class:`rexfs.problem.run_folder.RunFolder`, the one reader of result folders: a folder ``rexfs run``
wrote rebuilds the problem its ``result.json`` names; a forged candidate file, digest or friction
coefficient is refused in one line naming the file and the field; a robot run on a table is placed
as the pipeline placed it, its world-frame W_R turned into the object frame by the same rotation
the light reader (``rexfs simulate``) and the full rebuild (``rexfs.forces``) use."""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rexfs.cli import main
from rexfs.errors import InputError
from rexfs.problem.resolved import problem_digest
from rexfs.problem.run_folder import RunFolder, to_object_frame
from rexfs.spatial import rpy_matrix
from helpers import write_square

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The square's search, written by ``rexfs run``."""
    d = tmp_path_factory.mktemp("square")
    assert main(["run", str(write_square(d)), "--out", str(d / "out"), "--quiet"]) == 0
    (folder,) = [p.parent for p in (d / "out").rglob("result.json")]
    return folder


def test_a_run_folder_rebuilds_the_problem_its_result_names(run):
    folder = RunFolder(run)
    assert RunFolder(run / "result.json").path == run and folder.job == "search"
    cfg = folder.search_config()
    doc = json.loads((run / "result.json").read_text())
    assert problem_digest(cfg.problem) == doc["problem"]["digest"] == folder.result["problem"]["digest"]
    folder.require_contacts_match(cfg.problem, doc["contacts"])  # the contacts' data are the rebuilt ones
    assert folder.config() is folder.config()  # read once


def _copy(run, tmp_path, name, edit):
    d = tmp_path / name
    shutil.copytree(run, d)
    edit(d)
    return RunFolder(d)


def _refused(call, folder, field):
    with pytest.raises(InputError) as e:
        call()
    text = str(e.value)
    assert len(text.splitlines()) == 1 and text.startswith(f"{folder.where}: {field}: "), text
    return text


def test_a_forged_candidate_file_or_digest_is_refused(run, tmp_path):
    def mu(d):  # one candidate's mu raised in candidates.csv: another problem than result.json names
        lines = (d / "candidates.csv").read_text().splitlines()
        head, row = lines[0].split(","), lines[1].split(",")
        row[head.index("mu")] = "0.9"
        (d / "candidates.csv").write_text("\n".join([lines[0], ",".join(row), *lines[2:]]) + "\n")

    forged = _copy(run, tmp_path, "mu", mu)
    assert "another problem" in _refused(forged.search_config, forged, "problem.digest")

    def digest(d):
        doc = json.loads((d / "result.json").read_text())
        doc["problem"]["digest"] = "0" * 64
        (d / "result.json").write_text(json.dumps(doc))

    forged = _copy(run, tmp_path, "digest", digest)
    _refused(forged.search_config, forged, "problem.digest")

    def contact_mu(d):  # the digest still holds; the claim's friction does not
        doc = json.loads((d / "result.json").read_text())
        doc["contact_mu"][0] = 0.9
        (d / "result.json").write_text(json.dumps(doc))

    forged = _copy(run, tmp_path, "contact_mu", contact_mu)
    cfg = forged.search_config()
    _refused(lambda: forged.require_contacts_match(cfg.problem, forged.result["contacts"]), forged, "contact_mu")


def test_what_is_not_a_run_folder_is_one_line(run, tmp_path):
    with pytest.raises(InputError, match="not a result folder"):
        RunFolder(tmp_path).result
    (tmp_path / "result.json").write_text("[1, 2]")
    with pytest.raises(InputError, match="not an object"):
        RunFolder(tmp_path).result
    assert RunFolder(tmp_path).document == [1, 2]
    (tmp_path / "result.json").write_text('{"job": "search", "job": "grasp"}')
    with pytest.raises(InputError, match="appears twice"):
        RunFolder(tmp_path).result
    folder = _copy(run, tmp_path, "no_config", lambda d: (d / "config.toml").unlink())
    with pytest.raises(InputError, match="no config.toml: not a search run folder"):
        folder.search_config()


def test_world_points_back_to_the_object_frame():
    R, t = rpy_matrix(0.3, -0.2, 1.1), np.array([0.5, -0.1, 0.2])
    p, n = np.random.default_rng(0).normal(size=(2, 4, 3))
    back = to_object_frame(R, t, p @ R.T + t, n @ R.T)
    assert np.allclose(back[0], p, atol=1e-12) and np.allclose(back[1], n, atol=1e-12)


TABLE = 0.05  # m


@pytest.fixture(scope="module")
def tabletop():
    """The bundled cylinder grasp config with the cylinder lying on a table in its most probable stable
    pose, its W_R given in the world frame; the result of a run placed as the pipeline places it."""
    from rexfs.config.grasp import parse_grasp
    from rexfs.robots.clearance import place_object

    doc = tomllib.loads((ROOT / "configs/robot/cylinder_grasp.toml").read_text())
    doc["sampling"]["count"] = 60
    doc["pipeline"].pop("candidate_labels")
    doc["scene"] = {"table_height": TABLE, "stable_pose": 0, "yaw": 30.0, "task_frame": "world"}
    source = str(ROOT / "configs/robot/tabletop_cylinder.toml")
    R, t, _ = place_object(parse_grasp(doc, source))
    result = {"job": "grasp", "status": "reachable", "object_pose": {"rotation": R.tolist(), "position": t.tolist()},
              "chosen": {"contacts": [0, 1, 2]}, "config": {"path": source, "document": doc}}
    return result, doc


def test_a_tabletop_robot_run_is_placed_and_its_world_wrenches_turned(tabletop):
    result, doc = tabletop
    folder = RunFolder(result=result, where="g/result.json")
    placed = folder.placement()
    R, t = placed.rotation, placed.position
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1.0)
    mesh = placed.job.problem.geometry.to_trimesh()
    assert (mesh.vertices @ R.T + t)[:, 2].min() == pytest.approx(TABLE, abs=1e-9)  # it rests on the table
    world = np.array(doc["task"]["vertices"], float)
    V = placed.problem.wrench_set.vertices
    assert np.allclose(V[:, :3] @ R.T, world[:, :3], atol=1e-12)  # R f_object = f_world: gravity stays down
    assert np.allclose(V[:, 3:] @ R.T, world[:, 3:], atol=1e-12)
    # the light reader (no robot loaded: rexfs simulate) turns W_R by the recorded pose the same way
    from rexfs.problem.run_folder import task_in_object_frame

    light = task_in_object_frame(folder.echoed_scene(), folder.echoed_search().nominal, folder.object_pose()[0])
    assert np.array_equal(light.wrench_set.vertices, V)


def test_a_forged_object_pose_is_refused(tabletop):
    result, _ = tabletop
    forged = json.loads(json.dumps(result))
    forged["object_pose"]["position"][2] += 0.01
    folder = RunFolder(result=forged, where="g/result.json")
    _refused(folder.placement, folder, "object_pose.position")
    forged["object_pose"]["rotation"] = "up"
    _refused(RunFolder(result=forged, where="g/result.json").object_pose, folder, "object_pose.rotation")
