"""Collision avoidance of the reach job (``[collision]``, on by default; rexfs.robots.reach_collision) on
the UR5 alone (palm centre: ``tool0``; its 8 collision meshes, self-collision on): a target whose BMI
posture is collision-free stays reachable with separating planes that a fresh scene re-verifies; a
table through the arm's workspace that the BMI's posture dips into is cleared by the repair (never
reachable with a link inside the table, by pinocchio + coal's independent check); a BMI posture that
folds the wrist into the forearm is never reachable: the posture given comes from a least-squares
start and its planes hold, and with the BMI's posture alone (``starts = 0``) the answer is unknown;
``enabled = false`` says so."""

import json

import numpy as np
import pytest
import tomli_w

from rexfs.cli import main
from rexfs.collision import Rules, Scene, Table, separating_planes, urdf_collision_shapes, verify_planes
from rexfs.collision.check import check_collisions
from rexfs.config.reach import parse_reach
from rexfs.robots.ik import POS_TOL, IKProblem

UR5 = {"model": "ur5", "palm_link": "tool0"}
CLEAR = [0.5, -0.2, 0.2]    # the BMI's posture clears the robot itself and a table at z = 0
DIPS = [0.5, 0.3, 0.05]     # the BMI's posture puts the forearm ~2 cm below z = 0
FOLDED = [0.4, 0.0, 0.3]    # the BMI's posture folds the wrist ~1.5 cm into the forearm


def _run(tmp_path, name, target, scene=None, collision=None):
    doc = {"job": "reach", "name": name, "robot": UR5, "reach": {"target": target}, "output": {"plot": False}}
    if scene is not None:
        doc["scene"] = scene
    if collision is not None:
        doc["collision"] = collision
    cfg = tmp_path / f"{name}.toml"
    cfg.write_text(tomli_w.dumps(doc))
    assert main(["run", str(cfg), "--out", str(tmp_path / name), "--quiet"]) == 0
    return json.loads((tmp_path / name / "result.json").read_text()), doc, str(cfg)


def _bmi_posture(doc, source, target):
    """The IK BMI's own posture for ``target`` (the job's options), before any repair."""
    chain, palm, _, _, _, opts, *_ = parse_reach(doc, source)
    res = IKProblem(chain, palm).solve(np.asarray(target, float), **opts)
    assert res.outcome == "reachable"
    return chain, palm, res.joint_angles


def _table(height=0.0):
    return Scene((), table=Table(np.array([0.0, 0.0, 1.0]), height))


def _palm_error(chain, palm, angles, target):
    return float(np.linalg.norm(chain.fk(angles)[palm][1] - np.asarray(target)))


def test_a_collision_free_posture_stays_reachable_with_a_verified_certificate(tmp_path):
    result, doc, source = _run(tmp_path, "clear", CLEAR)
    block = result["collision"]
    assert block["enabled"] and block["self_collision"] and block["elements"] == 8 and block["scene"]["table"] is None
    (a,) = result["answers"]
    assert result["status"] == a["outcome"] == "reachable"
    c = a["collision"]
    assert c["repair"]["found"] and c["verified"]["ok"] and c["verified"]["self_pairs"] > 0 and c["check"]["ok"]
    chain, palm, _ = _bmi_posture(doc, source, CLEAR)
    assert _palm_error(chain, palm, a["joint_angles"], CLEAR) <= POS_TOL
    # the planes hold for the posture written, re-derived from the URDF (what a verifier would do)
    again = verify_planes(chain, urdf_collision_shapes(chain.urdf), a["joint_angles"], Scene(()), Rules(0.001, 0.0),
                          c["planes"])
    assert again["ok"] and again["planes_used"] == len(c["planes"]) > 0
    # a forged plane fails
    forged = [dict(p, offset=p["offset"] + 0.05) for p in c["planes"]]
    assert not verify_planes(chain, urdf_collision_shapes(chain.urdf), a["joint_angles"], Scene(()),
                             Rules(0.001, 0.0), forged)["ok"]


def test_a_table_through_the_bmi_posture_is_cleared_or_unknown(tmp_path):
    result, doc, source = _run(tmp_path, "table", DIPS, scene={"table_height": 0.0})
    chain, palm, bmi = _bmi_posture(doc, source, DIPS)
    rules = Rules(0.001, 0.0)
    before = check_collisions(chain.urdf, bmi, _table(), rules, chain)
    assert not before["ok"] and before["table_clearance"] < -0.01  # the BMI's own posture goes through the table
    assert result["collision"]["scene"]["table"] == {"normal": [0.0, 0.0, 1.0], "height": 0.0}
    (a,) = result["answers"]
    assert a["outcome"] in ("reachable", "unknown")
    if a["outcome"] == "unknown":
        assert a["joint_angles"] is None and a["collision"]["reason"]
        return
    after = check_collisions(chain.urdf, a["joint_angles"], _table(), rules, chain)
    assert after["ok"] and after["table_clearance"] >= 0.0
    assert a["collision"]["verified"]["table_gap"] >= 0.001 - 1e-9
    assert _palm_error(chain, palm, a["joint_angles"], DIPS) <= POS_TOL and a["position_error"] <= POS_TOL
    assert a["collision"]["bmi_joint_angles"] == pytest.approx(bmi)


def test_self_collision_a_folded_posture_is_never_reachable(tmp_path):
    result, doc, source = _run(tmp_path, "folded", FOLDED)
    chain, palm, bmi = _bmi_posture(doc, source, FOLDED)
    shapes, scene, rules = urdf_collision_shapes(chain.urdf), Scene(()), Rules(0.001, 0.0)
    # the BMI's posture has no separating planes for its self pairs: two links overlap
    assert not verify_planes(chain, shapes, bmi, scene, rules, separating_planes(chain, shapes, bmi, scene, rules))["ok"]
    (a,) = result["answers"]
    assert a["outcome"] in ("reachable", "unknown")
    if a["outcome"] == "reachable":  # from a least-squares start: its planes re-derived hold, the palm on target
        assert a["collision"]["start"].startswith("least squares") and "repaired from least squares" in a["message"]
        q = a["joint_angles"]
        assert verify_planes(chain, shapes, q, scene, rules, separating_planes(chain, shapes, q, scene, rules))["ok"]
        assert _palm_error(chain, palm, q, FOLDED) <= POS_TOL
    # the BMI's posture alone (starts = 0): too deep for the local repair, unknown with the reason
    only, _, _ = _run(tmp_path, "folded_bmi", FOLDED, collision={"starts": 0})
    (a,) = only["answers"]
    assert a["outcome"] == "unknown" and a["joint_angles"] is None and "not collision-free" in a["message"]
    assert not a["collision"]["repair"]["found"] and a["collision"]["bmi_joint_angles"] == pytest.approx(bmi)
    assert a["collision"]["attempts"] == [{"start": "bmi", "reason": a["collision"]["reason"]}]
    # with self-collision off, the same posture is reachable as the BMI found it
    off, _, _ = _run(tmp_path, "folded_off", FOLDED, collision={"self_collision": False})
    assert not off["collision"]["self_collision"] and off["answers"][0]["outcome"] == "reachable"
    assert off["answers"][0]["joint_angles"] == pytest.approx(bmi, abs=1e-6)


def test_collision_avoidance_off_says_so(tmp_path):
    result, doc, source = _run(tmp_path, "off", DIPS, scene={"table_height": 0.0}, collision={"enabled": False})
    assert result["collision"]["enabled"] is False and "collision avoidance is off" in result["collision"]["message"]
    (a,) = result["answers"]
    assert a["outcome"] == "reachable" and "collision" not in a
    _, _, bmi = _bmi_posture(doc, source, DIPS)
    assert a["joint_angles"] == pytest.approx(bmi)  # the BMI's posture, through the table
