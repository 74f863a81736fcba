"""Separating planes: built for a clear posture, verified by support functions; every forgery fails,
and so does pinocchio + coal's independent check of the same posture."""

import numpy as np
import pytest

from rexfs.collision import separating_planes, urdf_collision_shapes, verify_planes
from rexfs.collision.check import check_collisions

CLEAR = {"j1": 0.0, "j2": 0.0}   # the finger straight, 1 cm above the block's top (z = -0.02)
INSIDE = {"j1": 0.35, "j2": 0.0}  # the proximal link turned down into the block


def test_a_clear_posture_verifies(finger, block_scene, rules):
    shapes = urdf_collision_shapes(finger.urdf)
    planes = separating_planes(finger, shapes, CLEAR, block_scene, rules)
    assert planes and all(p["gap"] > 0 for p in planes)
    rep = verify_planes(finger, shapes, CLEAR, block_scene, rules, planes)
    assert rep["ok"], rep["message"]
    assert rep["min_gap"] > 0 and rep["table_gap"] > rules.clearance
    check = check_collisions(finger.urdf, CLEAR, block_scene, rules, finger)
    assert check["ok"], check["message"]
    assert check["deepest_penetration"] == 0.0 and check["links"]["proximal"]["distance"] == pytest.approx(0.01)


def test_a_joint_turned_into_the_object_fails_both_checks(finger, block_scene, rules):
    shapes = urdf_collision_shapes(finger.urdf)
    planes = separating_planes(finger, shapes, CLEAR, block_scene, rules)  # the planes of the clear posture
    rep = verify_planes(finger, shapes, INSIDE, block_scene, rules, planes)
    assert not rep["ok"] and "does not keep them" in rep["message"]
    fresh = separating_planes(finger, shapes, INSIDE, block_scene, rules)  # the best planes of the forged posture
    assert not verify_planes(finger, shapes, INSIDE, block_scene, rules, fresh)["ok"]
    check = check_collisions(finger.urdf, INSIDE, block_scene, rules, finger)
    assert not check["ok"] and check["deepest_penetration"] > 0.01
    assert check["deepest_link"] in ("distal", "proximal") or check["deepest_fingertip"] == "tip"


@pytest.mark.parametrize("forge", ["offset", "normal", "drop", "unit"])
def test_forged_planes_fail(finger, block_scene, rules, forge):
    shapes = urdf_collision_shapes(finger.urdf)
    planes = separating_planes(finger, shapes, CLEAR, block_scene, rules)
    k = int(np.argmin([p["gap"] for p in planes]))
    p = dict(planes[k])
    if forge == "offset":  # the plane moved past the link's side
        p["offset"] = p["offset"] + 0.02
    elif forge == "normal":  # turned away from the pair
        p["normal"] = [1.0, 0.0, 0.0]
    elif forge == "unit":
        p["normal"] = [2 * v for v in p["normal"]]
    forged = planes[:k] + ([] if forge == "drop" else [p]) + planes[k + 1:]
    rep = verify_planes(finger, shapes, CLEAR, block_scene, rules, forged)
    assert not rep["ok"]


def test_the_table_is_checked(finger, block_scene, rules):
    shapes = urdf_collision_shapes(finger.urdf)
    down = {"j1": 1.5, "j2": 1.5}  # curled down: the proximal link reaches z = -0.1, below the raised table
    from dataclasses import replace

    from rexfs.collision import Table

    high = replace(block_scene, pieces=(), table=Table(np.array([0.0, 0, 1]), -0.05))
    rep = verify_planes(finger, shapes, down, high, rules, [])
    assert not rep["ok"] and "table" in rep["message"]
    assert not check_collisions(finger.urdf, down, high, rules, finger)["ok"]


def test_a_distal_link_pressed_in_beside_its_tip_passes_only_the_rigid_body_rule(finger, block_scene, rules):
    """The distal link turned down until its corner is 1.4 mm inside the block (its tip sphere 1.6 mm above):
    with ``tip_body`` (the tip's whole rigid body may press tip_depth in) the planes verify; under the
    default rule the distal link keeps the clearance, so those planes, the best planes of the posture
    and pinocchio + coal's check all refuse it."""
    from dataclasses import replace

    shapes = urdf_collision_shapes(finger.urdf)
    pressed = {"j1": 0.04, "j2": 0.11}
    body = replace(rules, tip_body=True)
    planes = separating_planes(finger, shapes, pressed, block_scene, body)
    assert verify_planes(finger, shapes, pressed, block_scene, body, planes)["ok"]
    assert check_collisions(finger.urdf, pressed, block_scene, body, finger)["ok"]
    rep = verify_planes(finger, shapes, pressed, block_scene, rules, planes)
    assert not rep["ok"] and "distal" in rep["message"]
    assert not verify_planes(finger, shapes, pressed, block_scene, rules,
                             separating_planes(finger, shapes, pressed, block_scene, rules))["ok"]
    check = check_collisions(finger.urdf, pressed, block_scene, rules, finger)
    assert not check["ok"] and check["deepest_link"] == "distal" and 0.001 < check["deepest_penetration"] < 0.002
