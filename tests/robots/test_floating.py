"""The floating hand (rexfs.robots.floating): its six joints put the palm where asked, at every
orientation (the Euler angles' lock avoided by the fixed turn), as pinocchio reads the composed URDF
too; the palm starts face the contacts from outside the object; and from such a start the repair
finds a collision-free posture of the Allegro hand on a sphere, which the separating planes prove."""

import numpy as np
import pytest

from rexfs.collision import Rules, Scene, separating_planes, urdf_collision_shapes, verify_planes
from rexfs.robots.chain import load_urdf
from rexfs.robots.floating import FLOAT_JOINTS, FloatingHand, palm_starts
from rexfs.robots.ik import Contact, FingerSphere
from rexfs.spatial import rpy_matrix

PALM = "palm_link"
TIPS = ("link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip")
RADIUS = 0.04  # m: the sphere the hand holds


@pytest.fixture(scope="module")
def hand(tmp_path_factory):
    import os

    import trimesh

    from rexfs.robots.models import MODELS, model_urdf

    os.environ.setdefault("REXFS_CACHE", str(tmp_path_factory.mktemp("cache")))
    chain = load_urdf(model_urdf(MODELS["allegro_right"]))
    ball = trimesh.creation.icosphere(3, RADIUS)
    scene = Scene.from_pieces([ball.vertices], np.eye(3), np.zeros(3), mesh=ball)
    rules = Rules(tips=TIPS)
    return chain, scene, rules, FloatingHand(chain, PALM, scene, rules)


@pytest.mark.parametrize("rpy", [(0.3, -0.7, 1.1), (0.0, np.pi / 2, 0.0), (2.0, -np.pi / 2, -1.0), (np.pi, 0.2, 3.0)])
def test_the_floating_joints_put_the_palm_where_asked(hand, rpy):
    import pinocchio as pin

    chain, _, _, fh = hand
    R, p = rpy_matrix(*rpy), np.array([0.3, -0.2, 0.5])
    fingers = {j.name: (j.lower + j.upper) / 2 for j in chain.joints if j.kind != "fixed"}
    turn, angles = fh.angles(R, p, fingers)
    assert abs(angles["float_pitch"]) <= np.pi / 4 + 1e-9  # far from the lock, whatever the orientation
    Rb, pb = fh.palm_pose(turn, angles)
    assert np.allclose(Rb, R, atol=1e-12) and np.allclose(pb, p, atol=1e-12)
    floating = fh.chain(turn)
    model = pin.buildModelFromUrdf(str(floating.urdf))  # pinocchio reads the composed file on its own
    data = model.createData()
    q = pin.neutral(model)
    for name, value in angles.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    pin.framesForwardKinematics(model, data, q)
    M = data.oMf[model.getFrameId(PALM)]
    assert np.allclose(M.rotation, R, atol=1e-9) and np.allclose(M.translation, p, atol=1e-9)
    tip = floating.fk(angles)[TIPS[0]][1]  # the fingers hang from the palm as in the hand's own URDF
    own = chain.fk(fingers)
    assert np.allclose(tip, R @ (own[PALM][0].T @ (own[TIPS[0]][1] - own[PALM][1])) + p, atol=1e-12)


def _contacts(chain, directions):
    faces = [FingerSphere(link, np.zeros(3), 0.012) for link in TIPS]
    normals = np.array([d / np.linalg.norm(d) for d in directions])
    return [Contact(f, RADIUS * n, n) for f, n in zip(faces, normals)]


GRASP = [(-1.0, 0.7, 0.0), (-1.0, 0.0, 0.0), (-1.0, -0.7, 0.0), (1.0, 0.0, 0.0)]  # three fingers opposing the thumb


def test_the_palm_starts_face_the_contacts_from_outside(hand):
    chain, scene, _, fh = hand
    contacts = _contacts(chain, GRASP)
    pts = np.array([c.point for c in contacts])
    starts = palm_starts(chain, PALM, [c.face for c in contacts], pts, centre=np.zeros(3))
    assert len(starts) >= 24 and [s[0] for s in starts] == sorted(s[0] for s in starts)
    _, R, p, fingers = starts[0]
    assert np.linalg.norm(p) > RADIUS  # the palm outside the sphere
    poses = chain.fk(fingers)
    tips = np.array([R @ (poses[PALM][0].T @ (poses[t][1] - poses[PALM][1])) + p for t in TIPS])
    assert np.sqrt(np.mean(np.sum((tips - pts) ** 2, axis=1))) <= starts[0][0] + 1e-12  # the score bounds the miss


def test_the_floating_hand_holds_the_sphere_collision_free_and_proved(hand):
    from rexfs.collision.repair import repair_posture

    chain, scene, rules, fh = hand
    contacts = _contacts(chain, GRASP)
    pts = np.array([c.point for c in contacts])
    found = None
    for _, R, p, fingers in palm_starts(chain, PALM, [c.face for c in contacts], pts, centre=np.zeros(3))[:4]:
        turn, angles = fh.angles(R, p, fingers)
        rep = repair_posture(fh.model(turn), contacts, angles)
        if rep.angles is not None:
            found = turn, rep
            break
    assert found is not None, rep.message
    turn, rep = found
    floating = fh.chain(turn)
    angles = {**rep.angles}
    poses = floating.fk(angles)
    for c in contacts:  # each tip sphere's centre one radius out along its contact's normal
        assert np.linalg.norm(poses[c.face.link][1] - (c.point + 0.012 * c.normal)) <= 1e-5
    shapes = urdf_collision_shapes(floating.urdf)
    planes = separating_planes(floating, shapes, angles, scene, rules)
    assert planes and verify_planes(floating, shapes, angles, scene, rules, planes)["ok"]
    palm_centre = poses[PALM][1]
    assert np.linalg.norm(palm_centre) > RADIUS + rules.clearance
    moved = [dict(pl) for pl in planes]  # a plane pushed into the sphere proves nothing
    moved[0]["offset"] = moved[0]["offset"] - 0.02
    assert not verify_planes(floating, shapes, angles, scene, rules, moved)["ok"]
    assert set(FLOAT_JOINTS) <= set(angles)
