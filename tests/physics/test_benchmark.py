"""The whole hand in MuJoCo (rexfs.physics.benchmark) on the Panda gripper's box grasp: the whole
gripper colliding, position-controlled to its squeeze posture.

* the benchmark's force-closure protocol (``rexfs simulate --protocol fc``) holds against pushes along
  all six directions, and its negative controls fail: the fingers lifted off (the gripper's two are one
  joint), friction x 0.3, and a posture 2 cm inside the box (refused at the door);
* the task's own W_R (``rexfs simulate DIR``, the default on a robot folder): the four vertices of
  1.46 to 2.02 N hold, the heaviest (2.46 N down) creeps out: MuJoCo's soft contacts take ~0.9 mm of
  the squeeze's 4.8 mm at the fingers' 1000 N/m, below the 2.05 N per finger that vertex needs at
  mu 0.6 (the grip presses rho = 2.39 N); friction x 0.3 loses every vertex;
* ``--fingers spheres`` is the plan's own check (physics.json), and the fingertip-only hand is gone:
  ``--fingers hand`` on a search folder and ``simulate_dir(fingers="hand")`` on a robot one are one
  line pointing at the whole hand."""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from rexfs.cli import main
from rexfs.config.common import read_toml
from rexfs.config.grasp import parse_grasp
from rexfs.experiments.runner import resolve_paths
from rexfs.errors import InputError
from rexfs.physics import simulate_dir
from rexfs.physics.benchmark import DIRECTIONS, Protocol, fc_test
from rexfs.robots.clearance import build_scene, place_object

ROOT = Path(__file__).resolve().parents[2]
PANDA = ROOT / "configs" / "robot" / "panda_gripper_box.toml"


@pytest.fixture(scope="module")
def panda(tmp_path_factory):
    work = tmp_path_factory.mktemp("fc")
    doc = resolve_paths(read_toml(PANDA), PANDA.parent)
    doc["output"] = {"plot": False}
    cfg = work / "box.toml"
    cfg.write_text(tomli_w.dumps(doc))
    out = work / "box"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 0
    result = json.loads((out / "result.json").read_text())
    job = parse_grasp(doc, str(cfg))
    R, p, _ = place_object(job)
    scene, _ = build_scene(job, R, p)
    ch = result["chosen"]
    pose = (np.array(ch["palm_rotation"]), np.array(ch["palm_position"]))
    return out, result, (result["urdf"], result["palm_link"], pose), scene


def test_the_box_grasp_holds_in_all_six_directions(panda, capsys):
    out, result, _, _ = panda
    assert main(["simulate", str(out), "--protocol", "fc"]) == 0
    block = json.loads((out / "benchmark.json").read_text())
    assert block["success"] and [d["direction"] for d in block["directions"]] == [n for n, _ in DIRECTIONS]
    assert block["start_penetration"] <= 1e-3 and block["parameters"]["kp"] == 5.0
    for d in block["directions"]:
        assert d["moved"] < 0.05 and d["turned"] < 15 and d["creep"] < 0.005
    assert "fc success" in capsys.readouterr().out


def test_fingers_lifted_off_fail(panda):
    _, result, hand, scene = panda
    postures = copy.deepcopy(result["chosen"]["postures"])
    for key in ("pregrasp", "grasp", "squeeze"):  # the fingers held wide open but for 2 mm of the box
        if postures[key] is not None:
            postures[key]["panda_finger_joint1"] = postures[key]["panda_finger_joint2"] = 0.027
    block = fc_test(*hand, postures, scene.pieces, scene.mesh)
    assert not block["success"] and sum(not d["held"] for d in block["directions"]) >= 2


def test_friction_times_a_third_fails(panda):
    _, result, hand, scene = panda
    block = fc_test(*hand, result["chosen"]["postures"], scene.pieces, scene.mesh, Protocol(friction=(0.18, 0.006)))
    assert not block["success"]


def test_a_posture_2_cm_inside_is_refused_at_the_door(panda):
    _, result, (urdf, palm, (R, p)), scene = panda
    down = p + 0.02 * R[:, 2]  # the gripper pushed 2 cm further along its approach axis, into the box
    block = fc_test(urdf, palm, (R, down), result["chosen"]["postures"], scene.pieces, scene.mesh)
    assert not block["success"] and block["directions"] == [] and block["start_penetration"] > 0.01
    assert "failed at the door" in block["message"]


def test_a_folder_without_postures_is_one_error_line(tmp_path, capsys):
    (tmp_path / "result.json").write_text(json.dumps({"job": "grasp", "palm_link": "p", "chosen": {}}))
    assert main(["simulate", str(tmp_path), "--protocol", "fc"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "chosen.postures" in err[0] and "--fingers spheres" not in err[0]
    assert main(["simulate", str(tmp_path)]) == 2  # the default: the whole hand under W_R
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "chosen.postures" in err[0] and "--fingers spheres checks the plan" in err[0]


def test_the_default_is_the_whole_hand_under_the_tasks_wrenches(panda, capsys):
    out, result, _, _ = panda
    W = read_toml(out / "config.toml")["task"]["vertices"]  # the task frame is the object's, its centre the box's
    assert main(["simulate", str(out)]) == 0
    block = json.loads((out / "benchmark.json").read_text())
    assert block["protocol"] == "wrench" and block["parameters"]["kp"] == 5.0 and block["start_penetration"] <= 1e-3
    assert [d["direction"] for d in block["directions"]] == [f"w{k}" for k in range(len(W))]
    for d in block["directions"]:  # the criterion as documented: moved, turned and the creep over the last 0.5 s
        assert d["held"] == (d["moved"] < 0.05 and d["turned"] < 15 and d["creep"] is not None and d["creep"] < 0.005)
    # 1.96, 2.02, 2.02, 1.46 N hold; 2.46 N creeps out (module docstring)
    assert [d["held"] for d in block["directions"]] == [True, True, True, True, False]
    for d in block["directions"][:4]:
        assert d["moved"] < 1e-4 and d["creep"] < 1e-5
    assert block["directions"][4]["creep"] > 0.005 and not block["success"]  # it creeps out: module docstring
    line = capsys.readouterr().out
    assert "wrench failure" in line and "4/5 W_R vertices held" in line and "benchmark.json" in line


def test_the_wrench_test_fails_at_a_third_of_the_friction(panda):
    out = panda[0]
    assert main(["simulate", str(out), "--friction", "0.18", "0.006", "--quiet"]) == 0
    block = json.loads((out / "benchmark.json").read_text())
    assert block["protocol"] == "wrench" and block["parameters"]["friction"] == [0.18, 0.006]
    assert not any(d["held"] for d in block["directions"])


def test_spheres_are_the_plans_own_check(panda, tmp_path, capsys):
    out = panda[0]
    assert main(["simulate", str(out), "--no-bisection", "--fingers", "spheres", "--quiet"]) == 0
    doc = json.loads((out / "physics.json").read_text())
    assert doc["fingers"]["fingers"] == "spheres" and doc["held"] == doc["vertices"] == 5
    assert "the plan's own check" in doc["source"]["fingertips"]
    with pytest.raises(InputError, match="wrench protocol"):
        simulate_dir(out, fingers="hand", plot_file=False)
    (tmp_path / "result.json").write_text(json.dumps({"job": "search", "status": "optimal"}))
    capsys.readouterr()
    assert main(["simulate", str(tmp_path), "--fingers", "hand"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a search result has no hand" in err[0]


def test_the_dexgraspbench_export_refuses_a_hand_it_cannot_map(panda, capsys):
    out = panda[0]
    assert main(["export", str(out), "--format", "dexgraspbench"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "chosen.joint_angles" in err[0] and "Allegro" in err[0]
    assert main(["export", str(out), "--quiet"]) == 0  # the neutral record takes any robot
    assert json.loads((out / "grasp.export.json").read_text())["robot"]["palm_link"] == "panda_hand"


def test_the_tabletop_lift_carries_the_box_and_open_fingers_leave_it(panda, capsys):
    from rexfs.physics.benchmark import tabletop_test

    out, result, hand, scene = panda
    assert main(["simulate", str(out), "--protocol", "tabletop"]) == 0
    block = json.loads((out / "benchmark.json").read_text())
    assert block["success"] and block["lifted"]["rose"] > 0.095 and block["lifted"]["turned"] < 15
    assert "tabletop success" in capsys.readouterr().out
    postures = copy.deepcopy(result["chosen"]["postures"])
    for key in ("pregrasp", "grasp", "squeeze"):
        if postures[key] is not None:
            postures[key]["panda_finger_joint1"] = postures[key]["panda_finger_joint2"] = 0.027
    lost = tabletop_test(*hand, postures, scene.pieces, scene.mesh, scene.table)
    assert not lost["success"] and lost["lifted"]["rose"] < 0.01  # it stays on the table
