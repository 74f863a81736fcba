"""Robots from example-robot-data (extra ``robots``): the model registry, arm + hand composition,
fingertips from the URDF, our kinematics against pinocchio's, the pinocchio check of a posture, and
the Panda gripper pipeline end to end."""

import importlib.metadata
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import tomli_w

from rexfs.cli import main
from rexfs.config.common import read_toml
from rexfs.errors import InputError
from rexfs.robots.chain import load_urdf
from rexfs.robots.check import check_posture
from rexfs.robots.compose import Part, compose
from rexfs.robots.fingertips import fingertips
from rexfs.robots.ik import Contact, FingerFace, FingerSphere, IKProblem
from rexfs.robots.models import MODELS, model, model_urdf, package_share
from rexfs.spatial import rpy_matrix

ROOT = Path(__file__).resolve().parents[2]


def _robot(arm, hand, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)):
    a, h = MODELS[arm], MODELS[hand]
    path = compose(f"{arm}+{hand}", Part(model_urdf(a), a.keep_below, a.drop_below),
                   Part(model_urdf(h), h.keep_below, h.drop_below), a.flange, (xyz, rpy))
    return path, load_urdf(path)


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("REXFS_CACHE", str(tmp_path / "cache"))


def test_the_package_is_found_through_its_distribution():
    share = package_share()
    dist = importlib.metadata.distribution("example-robot-data")
    assert share.is_dir() and (share / "example-robot-data" / "robots").is_dir()
    assert str(share).startswith(str(Path(dist.locate_file("")).resolve()))
    for m in MODELS.values():
        assert model_urdf(m).is_file()


def test_every_model_loads_and_names_its_links():
    for m in MODELS.values():
        part = Part(model_urdf(m), m.keep_below, m.drop_below)
        chain = load_urdf(compose(m.name, part))
        for link in filter(None, (m.flange, m.palm, *(f["link"] for f in m.fingertips))):
            assert link in chain.links
    gripper = load_urdf(compose("g", Part(model_urdf(MODELS["panda_gripper"]), keep_below="panda_hand")))
    assert gripper.root == "panda_hand" and gripper.actuated == ("panda_finger_joint1", "panda_finger_joint2")
    arm = load_urdf(compose("a", Part(model_urdf(MODELS["panda"]), drop_below="panda_link8")))
    assert "panda_hand" not in arm.links and len(arm.actuated) == 7


def test_composition_mounts_the_hand_on_the_flange():
    xyz, rpy = np.array([0.01, -0.02, 0.095]), np.array([0.1, -0.2, 0.3])
    path, chain = _robot("ur5", "allegro_right", xyz, rpy)
    assert len(chain.actuated) == 6 + 16 and chain.joint("mount").kind == "fixed"
    rng = np.random.default_rng(0)
    angles = {n: rng.uniform(chain.joint(n).lower, chain.joint(n).upper) for n in chain.actuated}
    poses = chain.fk(angles)
    Rf, pf = poses["tool0"]
    Rp, pp = poses["palm_link"]
    assert np.allclose(Rp, Rf @ rpy_matrix(*rpy), atol=1e-12) and np.allclose(pp, Rf @ xyz + pf, atol=1e-12)
    meshes = [m.get("filename") for m in ET.parse(path).getroot().iter("mesh")]
    assert meshes and all(Path(f).is_absolute() and Path(f).is_file() for f in meshes)  # package:// resolved


@pytest.mark.parametrize("arm, hand, rpy", [("ur5", "allegro_right", (0, 0, 0)), ("ur5", "allegro_left", (0, 0, 1)),
                                            ("panda", "panda_gripper", (0, 0, -np.pi / 4))])
def test_our_forward_kinematics_equals_pinocchios(arm, hand, rpy):
    """Independent kinematics: pinocchio's own URDF parser and FK against our chain, every link,
    at random joint values within the limits (prismatic fingers included)."""
    path, chain = _robot(arm, hand, (0.0, 0.0, 0.1), rpy)
    m = pin.buildModelFromUrdf(str(path))
    d = m.createData()
    rng = np.random.default_rng(1)
    for _ in range(5):
        angles = {n: rng.uniform(chain.joint(n).lower, chain.joint(n).upper) for n in chain.actuated}
        q = pin.neutral(m)
        for n, v in angles.items():
            q[m.joints[m.getJointId(n)].idx_q] = v
        pin.forwardKinematics(m, d, q)
        pin.updateFramePlacements(m, d)
        ours = chain.fk(angles)
        for link in chain.links:
            T = d.oMf[m.getFrameId(link, pin.BODY)]
            assert np.abs(T.rotation - ours[link][0]).max() <= 1e-9
            assert np.abs(T.translation - ours[link][1]).max() <= 1e-9
    # the limits pinocchio reads are ours
    for n in chain.actuated:
        i = m.joints[m.getJointId(n)].idx_q
        assert (m.lowerPositionLimit[i], m.upperPositionLimit[i]) == pytest.approx(
            (chain.joint(n).lower, chain.joint(n).upper), abs=1e-12)


def test_fingertips_from_the_collision_geometry():
    allegro = fingertips(model_urdf(MODELS["allegro_right"]), MODELS["allegro_right"].fingertips)
    assert [t.link for t in allegro] == ["link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip"]
    assert all(isinstance(t, FingerSphere) and t.radius == 0.012 and not t.centre.any() for t in allegro)
    left, right = fingertips(model_urdf(MODELS["panda_gripper"]), MODELS["panda_gripper"].fingertips)
    # the rubber pad: box (17.5, 15.2, 18.5) mm at (0, +-7.58, 45.25) mm; its inner face at y = 7.58 - 7.6 mm
    assert isinstance(left, FingerFace) and np.allclose(left.normal, [0, -1, 0])
    assert np.allclose(left.vertices[:, 1], 7.58e-3 - 7.6e-3) and np.allclose(right.vertices[:, 1], -7.58e-3 + 7.6e-3)
    assert np.allclose(np.ptp(left.vertices, axis=0), [17.5e-3, 0, 18.5e-3])
    (point,) = fingertips(model_urdf(MODELS["panda_gripper"]),
                          [{"link": "panda_leftfinger", "point": [0, 0, 0.05], "normal": [0, -1, 0]}], "points")
    assert point.vertices.shape == (1, 3)
    with pytest.raises(InputError, match="box collision needs the normal"):
        fingertips(model_urdf(MODELS["panda_gripper"]), [{"link": "panda_leftfinger", "collision": 3}])
    with pytest.raises(InputError, match="has 0 collision elements"):
        fingertips(model_urdf(MODELS["ur5"]), [{"link": "world"}])


def test_a_sphere_tip_touches_at_centre_minus_radius_normal():
    """The hand BMI with a sphere tip: the found posture puts the tip centre at x + r c, so the
    sphere point -r c from the centre (whose outward normal is -c) is the contact point."""
    path, chain = _robot("ur5", "allegro_right")
    tip = fingertips(path, [{"link": "link_3.0_tip"}])[0]
    rng = np.random.default_rng(3)
    angles = {n: 0.5 * rng.uniform(chain.joint(n).lower, chain.joint(n).upper) for n in chain.actuated}
    R, p = chain.fk(angles)["link_3.0_tip"]
    c = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    x = p - tip.radius * c
    ik = IKProblem(chain, None, [Contact(tip, x, c)], base_link="palm_link")
    r = ik.solve(None, max_iter=30, restarts=4)
    assert r.outcome == "reachable"
    Rb, pb = r.base_pose
    poses = chain.fk(r.joint_angles)
    R0, p0 = poses["palm_link"]
    centre = Rb @ R0.T @ (poses["link_3.0_tip"][1] - p0) + pb
    assert np.linalg.norm(centre - tip.radius * c - x) <= 1e-4


@pytest.mark.parametrize("body, field, needle", [
    ('model = "ur6"', "robot.model", "known: ur5, ur10, panda"),
    ('model = "allegro_right"', "robot.model", "unknown arm model"),
    ('model = "ur5"\nhand = "ur10"', "robot.hand", "unknown hand model"),
    ('model = "ur5"\nurdf = "x.urdf"', "robot.model", "not both"),
    ('hand = "allegro_right"', "robot.hand", "give robot.model"),
    ('model = "ur5"\nmount = {xyz = [0, 0, 0.1]}', "robot.mount", "give robot.hand"),
])
def test_robot_config_errors_name_the_field(tmp_path, capsys, body, field, needle):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(f'job = "reach"\n[robot]\n{body}\n[reach]\ntarget = [0.5, 0, 0.4]\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert field in err and needle in err and "bad.toml" in err


def test_a_model_that_is_not_installed_names_the_extra(tmp_path, capsys, monkeypatch):
    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", missing)
    assert main(["run", str(ROOT / "configs/robot/panda_gripper_box.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "robot.model" in err and "example-robot-data" in err and "pip install 'rexfs[robots]'" in err
    with pytest.raises(InputError, match="unknown hand model"):
        model("ur5", "hand", "robot.hand")


def test_panda_gripper_with_named_points(tmp_path, monkeypatch):
    """fingertips = "points": a named point and normal on each finger (the pad centres) instead of
    the pad faces; the grasp found puts both points on their contacts (pinocchio's check)."""
    monkeypatch.setenv("REXFS_CACHE", str(tmp_path / "cache"))
    doc = read_toml(ROOT / "configs/robot/panda_gripper_box.toml")
    doc["hand"] = {"fingertips": "points", "fingers": [
        {"link": "panda_leftfinger", "point": [0.0, -2e-5, 0.04525], "normal": [0.0, -1.0, 0.0]},
        {"link": "panda_rightfinger", "point": [0.0, 2e-5, 0.04525], "normal": [0.0, 1.0, 0.0]}]}
    doc["output"] = {"plot": False}
    cfg = tmp_path / "points.toml"
    cfg.write_text(tomli_w.dumps(doc))
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    res = json.loads((tmp_path / "out" / "result.json").read_text())
    assert res["status"] == "reachable" and res["check"]["ok"]
    chain = load_urdf(res["urdf"])
    poses = chain.fk(res["chosen"]["joint_angles"])
    for link, x in zip(res["chosen"]["finger_faces"], res["chosen"]["contact_points"]):
        R, p = poses[link]
        local = [0.0, -2e-5 if link == "panda_leftfinger" else 2e-5, 0.04525]
        assert np.linalg.norm(R @ local + p - x) <= 1e-4


@pytest.fixture(scope="module")
def panda_result(tmp_path_factory):
    doc = read_toml(ROOT / "configs/robot/panda_gripper_box.toml")
    doc["output"] = {"plot": False}  # the pictures: tests/robots/test_allegro_pipeline.py
    cfg = tmp_path_factory.mktemp("panda") / "panda_gripper_box.toml"
    cfg.write_text(tomli_w.dumps(doc))
    out = cfg.parent / "run"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 0
    return json.loads((out / "result.json").read_text())


def test_panda_gripper_pipeline_end_to_end(panda_result):
    doc = panda_result
    assert doc["status"] == "reachable" and doc["search"]["status"] == "optimal"
    ch = doc["chosen"]
    path = Path(doc["urdf"])
    chain = load_urdf(path)
    assert set(ch["joint_angles"]) == set(chain.actuated)  # every joint by its URDF name
    assert ch["joint_angles"]["panda_finger_joint1"] == pytest.approx(ch["joint_angles"]["panda_finger_joint2"])
    check = doc["check"]
    assert check["library"] == "pinocchio" and check["ok"] and check["max_position_error"] <= 1e-4
    assert len(check["fingertips"]) == 2 and check["joints_within_limits"]
    # the contacts are on opposite faces of the box, 5 cm apart, within the gripper's 8 cm opening
    p = np.array(ch["contact_points"])
    assert abs(abs(p[0, 1] - p[1, 1]) - 0.05) <= 1e-6


def test_a_forged_posture_fails_the_check(panda_result):
    doc = panda_result
    ch = doc["chosen"]
    path = Path(doc["urdf"])
    left, right = fingertips(path, MODELS["panda_gripper"].fingertips)
    faces = {"panda_leftfinger": left, "panda_rightfinger": right}
    contacts = [Contact(faces[f], x, n) for f, x, n in zip(ch["finger_faces"], ch["contact_points"],
                                                            ch["contact_normals"])]
    mimics = [("panda_finger_joint2", "panda_finger_joint1", 1.0, 0.0)]
    angles = dict(ch["joint_angles"])
    found = check_posture(path, angles, contacts, mimics)
    assert found["ok"]
    moved = {**angles, "panda_joint2": angles["panda_joint2"] + 0.01}  # the shoulder: the pads tilt by 0.01 rad
    bad = check_posture(path, moved, contacts, mimics)
    assert not bad["ok"] and bad["max_position_error"] > 1e-4 and bad["max_normal_error"] > 1e-3
    wider = {**angles, "panda_finger_joint1": angles["panda_finger_joint1"] + 1e-3,
             "panda_finger_joint2": angles["panda_finger_joint2"] + 1e-3}  # both pads 1 mm off the box
    bad = check_posture(path, wider, contacts, mimics)
    # 1 mm along each pad's normal, on top of the found posture's own error e: |e + d| is within e of |d|
    assert not bad["ok"] and abs(bad["max_position_error"] - 1e-3) <= found["max_position_error"] + 1e-9
    swapped = [Contact(c.face, d.point, d.normal) for c, d in zip(contacts, contacts[::-1])]
    assert not check_posture(path, angles, swapped, mimics)["ok"]
    out = {**angles, "panda_joint6": -0.1}  # below the limit -0.0175 rad
    bad = check_posture(path, out, contacts, mimics)
    assert not bad["ok"] and not bad["joints_within_limits"]
    unequal = {**angles, "panda_finger_joint2": angles["panda_finger_joint2"] - 1e-3}
    bad = check_posture(path, unequal, contacts, mimics)
    assert not bad["ok"] and "panda_finger_joint2" in bad["message"]


@pytest.mark.parametrize("edit, field, needle", [
    (lambda d: d["hand"].update(fingertips="points"), "hand.fingers", "needs a point and a normal"),
    (lambda d: d["hand"].update(fingers=[{"link": "panda_hand"}, {"link": "panda_leftfinger"}]), "hand.fingers",
     "collision geometry of 'panda_hand' is a mesh"),
    (lambda d: d["hand"].update(fingers=[{"link": "panda_leftfinger", "collision": 3},
                                         {"link": "panda_rightfinger", "collision": 3, "normal": [0, 1, 0]}]),
     "hand.fingers", "needs the normal"),
    (lambda d: d["hand"].update(fingers=[{"link": "nail"}, {"link": "panda_leftfinger"}]), "hand.fingers", "nail"),
    (lambda d: d["grasp"].update(fingers=3), "grasp.fingers", "2 finger faces"),
    (lambda d: d["robot"].update(palm_link="panda_leftfinger"), "hand.fingers", "does not hang below the palm"),
    (lambda d: d["pipeline"].update(finger_links=["panda_leftfinger"]), "pipeline.finger_links", "hand.fingers"),
])
def test_hand_config_errors_name_the_field(tmp_path, capsys, edit, field, needle):
    doc = read_toml(ROOT / "configs/robot/panda_gripper_box.toml")
    edit(doc)
    cfg = tmp_path / "bad.toml"
    cfg.write_text(tomli_w.dumps(doc))
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert field in err and needle in err and "bad.toml" in err


def test_a_reach_job_with_a_model_robot(tmp_path):
    """``job = "reach"`` takes the same [robot] keys: the UR5 + Allegro palm reaches a target 0.5 m
    away (pinocchio's FK agrees to 1e-4 m) and provably not one 2 m away (the UR5 reaches ~0.85 m)."""
    cfg = tmp_path / "reach.toml"
    cfg.write_text('job = "reach"\n[robot]\nmodel = "ur5"\nhand = "allegro_right"\nmount = {xyz = [0, 0, 0.095]}\n'
                   '[reach]\ntargets = [[0.4, 0.1, 0.3], [2.0, 0.0, 0.0]]\nmax_iter = 40\n[output]\nplot = false\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    near, far = json.loads((tmp_path / "out" / "result.json").read_text())["answers"]
    assert near["palm_link"] == "palm_link" and (near["outcome"], far["outcome"]) == ("reachable", "unreachable")
    m = pin.buildModelFromUrdf(near["urdf"])
    d = m.createData()
    q = pin.neutral(m)
    for n, v in near["joint_angles"].items():
        q[m.joints[m.getJointId(n)].idx_q] = v
    pin.framesForwardKinematics(m, d, q)
    assert np.linalg.norm(d.oMf[m.getFrameId("palm_link", pin.BODY)].translation - near["target"]) <= 1e-4


def test_finger_clearance_keeps_the_finger_outside_the_tangent_plane():
    """``clearance``: every joint frame of the touching finger at least that far outside the contact's
    tangent plane in the posture found; a contact whose tangent plane the finger cannot clear
    (the palm pinned beyond it) is proved unreachable."""
    path, chain = _robot("ur5", "allegro_right")
    tip = fingertips(path, [{"link": "link_3.0_tip"}])[0]
    angles = {n: (chain.joint(n).lower + chain.joint(n).upper) / 2 for n in chain.actuated}
    poses = chain.fk(angles)
    R, p = poses["link_3.0_tip"]
    c = R[:, 0]  # the object's normal: across the phalanx
    x = p - tip.radius * c
    ik = IKProblem(chain, None, [Contact(tip, x, c)], base_link="palm_link", clearance=0.01)
    r = ik.solve(None, max_iter=30, restarts=4)
    assert r.outcome == "reachable"
    Rb, pb = r.base_pose
    found = chain.fk(r.joint_angles)
    R0, p0 = found["palm_link"]
    for j in chain.path_to("link_3.0_tip")[-5:]:  # the finger's frames, below the palm
        assert c @ (Rb @ R0.T @ (found[j.child][1] - p0) + pb - x) >= 0.01 - 1e-6
    # the palm (the floating base) held 5 cm inside the plane: the finger's first frame (link_0.0) is
    # 4.35 cm from the palm origin, so no posture clears the plane
    inside = IKProblem(chain, None, [Contact(tip, x, c)], [(-c, 0.05 - c @ x)], base_link="palm_link", clearance=0.0)
    assert inside.solve(None, max_iter=30, restarts=2).outcome == "unreachable"
