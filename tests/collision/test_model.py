"""The pinocchio + coal collision model: distances and their gradients, self-collision (in the model and
in the plane certificate), the fingertip rule."""

import numpy as np
import pytest

from rexfs.collision import Rules, Scene
from rexfs.collision.model import CollisionModel
from rexfs.robots.chain import load_urdf


@pytest.fixture(scope="module")
def allegro():
    from rexfs.robots.models import MODELS, model_urdf

    chain = load_urdf(model_urdf(MODELS["allegro_right"]))
    return chain, CollisionModel(chain, Scene(()), Rules())


def _zero(chain):
    return {n: float(np.clip(0.0, chain.joint(n).lower, chain.joint(n).upper)) for n in chain.actuated}


def test_a_finger_folded_into_the_palm_is_a_self_collision(allegro):
    chain, cm = allegro
    d, _, _ = cm.evaluate(_zero(chain))
    assert d.min() > 0  # the open hand: no pair touches (its designed overlaps are excluded)
    assert cm.excluded == (("palm_link#0", "link_13.0#0"),)  # the thumb's base sits in the palm at zero
    fold = _zero(chain) | {j: chain.joint(j).upper for j in ("joint_12.0", "joint_13.0", "joint_14.0", "joint_15.0")}
    d, _, _ = cm.evaluate(fold)
    worst = cm.pairs[int(np.argmin(d))]
    assert d.min() < -0.01 and {worst.first, worst.second} == {"palm_link#0", "link_15.0_tip#0"}
    assert worst.kind == "self"


def test_the_certificate_proves_the_open_hand_apart_and_refutes_the_folded_one(allegro):
    """Self-collision in the plane certificate: the open hand's planes verify (the verifier derives the
    pairs itself), the folded thumb has no plane that keeps it out of the palm, and the open hand's
    planes do not carry over to the folded posture."""
    from rexfs.collision import separating_planes, urdf_collision_shapes, verify_planes

    chain, cm = allegro
    shapes, scene, rules = urdf_collision_shapes(chain.urdf), Scene(()), Rules()
    open_hand = _zero(chain)
    planes = separating_planes(chain, shapes, open_hand, scene, rules)
    rep = verify_planes(chain, shapes, open_hand, scene, rules, planes)
    assert rep["ok"] and rep["self_pairs"] > 0 and rep["planes_used"] == len(planes) > 0
    fold = open_hand | {j: chain.joint(j).upper for j in ("joint_12.0", "joint_13.0", "joint_14.0", "joint_15.0")}
    own = verify_planes(chain, shapes, fold, scene, rules, separating_planes(chain, shapes, fold, scene, rules))
    assert not own["ok"] and any("link_15.0_tip#0" in p and "palm_link#0" in p for p in own["problems"])
    carried = verify_planes(chain, shapes, fold, scene, rules, planes)
    assert not carried["ok"]
    # a close pair without its plane is refused (every plane here is between two links: the scene is empty)
    assert "no separating plane" in verify_planes(chain, shapes, open_hand, scene, rules, planes[1:])["message"]
    off = verify_planes(chain, shapes, fold, scene, rules, [], self_collision=False)
    assert off["ok"] and off["self_pairs"] == 0  # self_collision = false: nothing to prove between links


def test_adjacent_links_are_never_paired(allegro):
    chain, cm = allegro
    body = chain.rigid_bodies()
    adjacent = {frozenset((body[j.parent], body[j.child])) for j in chain.joints if j.kind != "fixed"}
    for p in cm.pairs:
        a, b = (s.split("#")[0] for s in (p.first, p.second))
        assert body[a] != body[b] and frozenset((body[a], body[b])) not in adjacent


def test_gradients_match_finite_differences(finger, block_scene, rules):
    cm = CollisionModel(finger, block_scene, rules)
    x = {"j1": 0.2, "j2": -0.3}
    d, grad, _ = cm.evaluate(x, jacobian=True)
    eps = 1e-6
    for k, name in enumerate(cm.free):
        d2, _, _ = cm.evaluate(x | {name: x[name] + eps})
        assert np.allclose((d2 - d) / eps, grad[:, k], atol=1e-4)


def test_the_fingertip_may_press_into_the_object_only(finger, block_scene, rules):
    cm = CollisionModel(finger, block_scene, rules)
    names = {(p.first, p.second): p for p in cm.pairs}
    # the tip may press tip_depth into the block; the distal link it is fixed to, and the proximal link, keep 1 mm
    assert names[("tip#0", "piece0")].gap == -rules.tip_depth
    assert names[("distal#0", "piece0")].gap == rules.clearance and names[("proximal#0", "piece0")].gap == rules.clearance
    assert names[("tip#0", "table")].gap == rules.clearance  # the table: the clearance for every link
    from dataclasses import replace

    body = {(p.first, p.second): p for p in CollisionModel(finger, block_scene, replace(rules, tip_body=True)).pairs}
    assert body[("distal#0", "piece0")].gap == -rules.tip_depth  # tip_body: the tip's whole rigid body
    assert body[("proximal#0", "piece0")].gap == rules.clearance


def test_a_tip_without_geometry_lends_the_allowance_to_the_link_it_is_fixed_to(tmp_path, block_scene, rules):
    from helpers import FINGER

    bare = FINGER.replace('<link name="tip"><collision><geometry><sphere radius="0.01"/></geometry></collision></link>',
                          '<link name="tip"/>')
    assert bare != FINGER
    (tmp_path / "bare.urdf").write_text(bare)
    cm = CollisionModel(load_urdf(tmp_path / "bare.urdf"), block_scene, rules)
    names = {(p.first, p.second): p for p in cm.pairs}
    assert names[("distal#0", "piece0")].gap == -rules.tip_depth  # the distal link carries the (bare) tip
    assert names[("proximal#0", "piece0")].gap == rules.clearance


@pytest.mark.parametrize("depth", [0.0005, 0.0015, 0.003])
def test_the_signed_distance_is_minus_the_deepest_point_of_a_box_pressed_in(depth):
    """A box pressed ``depth`` into a block, tilted so that a corner leads: coal's signed distance is
    minus the penetration depth, and no point of the box lies deeper inside the block than that (the
    fingertip rule's bound, checked against trimesh's signed distance of the box's corners)."""
    import coal
    import trimesh

    from rexfs.spatial import rpy_matrix

    block = trimesh.creation.box([0.1, 0.1, 0.04])  # top at z = 0.02
    R = rpy_matrix(0.4, 0.3, 0.2)
    half = np.array([0.01, 0.015, 0.02])
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half @ R.T
    p = np.array([0.0, 0.0, 0.02 - depth - corners[:, 2].min()])  # the lowest corner depth below the top
    d = coal.distance(coal.Box(*(2 * half)), coal.Transform3s(R, p), coal.Box(0.1, 0.1, 0.04), coal.Transform3s(),
                      coal.DistanceRequest(), coal.DistanceResult())
    deepest = float(trimesh.proximity.signed_distance(block, corners + p).max())
    assert deepest == pytest.approx(depth, abs=1e-9) and d == pytest.approx(-depth, abs=1e-6)
