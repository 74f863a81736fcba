"""IK as BMIs (eq. 18-21): reachable answers verified by independent FK, proofs of unreachability
that a nonlinear solver never contradicts, joint limits, finger contacts, bad input."""

import numpy as np
import pytest
from test_chain import etree_fk, write_2r

from rexfs.errors import InputError
from rexfs.robots.chain import load_urdf
from rexfs.robots.ik import POS_TOL, Contact, IKProblem, half_angle_box
from rexfs.robots.models import BUILTIN_URDF, builtin_faces, builtin_robot
from rexfs.robots.nonlinear_ik import nonlinear_ik


@pytest.fixture(scope="module")
def arm():
    c = builtin_robot()
    return c, IKProblem(c, "palm")


def test_half_angle_box_and_chord():
    (clo, chi), (slo, shi), (g, h) = half_angle_box(-np.pi / 2, np.pi)
    t = np.linspace(-np.pi / 4, np.pi / 2, 50)
    assert np.all((np.cos(t) >= clo - 1e-12) & (np.cos(t) <= chi + 1e-12))
    assert np.all((np.sin(t) >= slo - 1e-12) & (np.sin(t) <= shi + 1e-12))
    assert np.all(g[0] * np.cos(t) + g[1] * np.sin(t) >= h - 1e-12)  # the arc is on the chord's side
    assert g[0] * np.cos(np.pi) + g[1] * np.sin(np.pi) < h           # the opposite point is cut off


def test_reachable_targets_verified_by_independent_fk(arm):
    c, P = arm
    rng = np.random.default_rng(7)
    found = 0
    for _ in range(8):
        a = {n: rng.uniform(0.8 * c.joint(n).lower, 0.8 * c.joint(n).upper) for n in c.actuated[:6]}
        target = c.fk(a)["palm"][1]  # reachable by construction
        r = P.solve(target)
        assert r.outcome in ("reachable", "unknown")
        if r.outcome == "reachable":
            found += 1
            assert set(r.joint_angles) == set(c.actuated)
            assert c.within_limits(r.joint_angles)
            _, t = etree_fk(BUILTIN_URDF, r.joint_angles, "palm")
            assert np.linalg.norm(t - target) <= 1e-4
    assert found >= 6


def test_far_targets_are_proved_unreachable_quickly(arm):
    c, P = arm
    for target in ([1.2, 0.0, 0.4], [0.0, -1.0, 0.5], [0.3, 0.3, 1.6]):
        r = P.solve(target)
        # one SDP for the exact target, one for its tolerance ball: both trace heuristics infeasible
        assert r.outcome == "unreachable" and r.sdp_calls == 2 and r.time < 1.0
        assert nonlinear_ik(c, "palm", target, starts=3)[0] is None


def test_shoulder_circle_is_tight(arm):
    """Just beyond the maximal reach along x (0.845 m from the shoulder) is proved unreachable; a bit
    inside is reachable (the first joint's quaternion is an expression, not a free variable)."""
    c, P = arm
    shoulder = np.array([0.07, 0.0, 0.352])
    assert P.solve(shoulder + [0.86, 0, 0]).outcome == "unreachable"
    assert P.solve(shoulder + [0.80, 0, 0]).outcome == "reachable"


def test_joint_limits_bite(tmp_path):
    """2R arm, j1 in [0, 0.5]: a target at angle -1 rad is out of limits (the relaxation proves it);
    the same target with j1 in [-1.5, 0.5] is reachable."""
    target = [2 * np.cos(-1.0), 2 * np.sin(-1.0), 0.0]
    tight = load_urdf(write_2r(tmp_path, lo=0.0, hi=0.5))
    r = IKProblem(tight, "tip").solve(target)
    assert r.outcome == "unreachable"
    assert nonlinear_ik(tight, "tip", target, starts=5)[0] is None
    wide = load_urdf(write_2r(tmp_path, lo=-1.5, hi=0.5))
    r = IKProblem(wide, "tip").solve(target)
    assert r.outcome == "reachable" and abs(r.joint_angles["j1"] + 1.0) < 1e-4


def test_hand_contacts_floating_palm_then_arm():
    """Eq. (20)-(21): finger faces on given points with opposed normals; the palm pose found by the
    hand BMI is then reached by the arm (orientation too), and the full chain touches the points."""
    c = builtin_robot()
    faces = builtin_faces()
    angles = dict.fromkeys(c.actuated, 0.0)
    angles.update(joint_1=0.1, joint_2=0.4, joint_3=-0.3, joint_4=0.2, joint_5=1.0, joint_6=0.3,
                  finger_a_j1=0.3, finger_a_j2=0.2, finger_b_j1=0.1, finger_b_j2=0.5, finger_c_spread=0.2,
                  finger_c_j1=0.4, finger_c_j2=0.1)
    poses = c.fk(angles)
    contacts = []
    for f in faces:
        R, p = poses[f.link]
        contacts.append(Contact(f, p + R @ f.vertices.mean(0), -(R @ f.normal)))
    from rexfs.robots.reachability import Reachability

    ans, tries = Reachability(c, "palm", faces, attempts=4).check(np.array([k.point for k in contacts]),
                                                                  np.array([k.normal for k in contacts]))
    assert ans is not None, tries
    full = c.fk(ans["joint_angles"])
    for k, i in enumerate(ans["assignment"]):
        R, p = full[faces[i].link]
        n = R @ faces[i].normal
        assert np.arccos(np.clip(-n @ contacts[k].normal, -1, 1)) <= 1e-3
        V = (R @ faces[i].vertices.T).T + p
        assert abs((contacts[k].point - V[0]) @ n) <= 1e-4  # on the face's plane


def test_bad_ik_inputs(arm):
    c, P = arm
    with pytest.raises(InputError):
        IKProblem(c, "hand")
    with pytest.raises(InputError):
        IKProblem(c, None)
    with pytest.raises(InputError):
        P.solve([0.5, 0.1])
    with pytest.raises(InputError):
        P.solve([np.nan, 0, 0])


def test_reduced_accuracy_farkas_ray_checked_independently():
    """infeasibility_proof: a valid ray passes, a perturbed or wrong-sign one does not."""
    import scipy.sparse as sp

    from rexfs.solvers.conic import Nonnegative, infeasibility_proof

    # x >= 1 and x <= 0 (|x| <= 2): rows -x + s1 = -1, x + s2 = 0, s in R+^2; ray y = (1, 1)
    A = sp.csc_matrix(np.array([[-1.0], [1.0]]))
    b = np.array([-1.0, 0.0])
    cones = [Nonnegative(2)]
    assert infeasibility_proof(A, b, cones, np.array([1.0, 1.0]), 2.0) is not None
    assert infeasibility_proof(A, b, cones, np.array([1.0, 0.5]), 2.0) is None      # A'y != 0 eats the margin
    assert infeasibility_proof(A, b, cones, np.array([-1.0, -1.0]), 2.0) is None    # projected to 0


def test_boundary_targets_end_with_an_answer(arm):
    """Targets beyond the reach in every direction end as proofs. (On the first 10,000-sample map,
    2.8 % ended numerical_failure: clarabel stopped at AlmostPrimalInfeasible / NumericalError; the
    retry without equilibration and our own Farkas-ray check turned all of them into answers.)"""
    c, P = arm
    shoulder = np.array([0.07, 0.0, 0.352])
    rng = np.random.default_rng(11)
    for _ in range(10):  # beyond 0.845 m from the shoulder circle, in a vertical plane through the z axis
        el, az = rng.uniform(-0.6, 0.6), rng.uniform(-np.pi, np.pi)
        t = shoulder + (0.86 + 0.2 * rng.random()) * np.array([np.cos(el), 0.0, np.sin(el)])
        t = np.array([t[0] * np.cos(az), t[0] * np.sin(az), t[2]])
        r = P.solve(t)
        assert r.outcome == "unreachable", r.message


SHOULDER = np.array([0.07, 0.0, 0.352])
REACH = 0.845  # upper arm 0.36 m + forearm, wrist and palm 0.485 m, stretched along x


def test_unreachable_means_no_posture_within_the_tolerance(arm):
    """A target 0.5 * POS_TOL beyond the maximal reach: least squares puts the palm within POS_TOL
    of it, so it is reachable to that tolerance (it was "unreachable (proof)": the proof excluded
    only the exact target, a contradiction with the cross-check). 2 * POS_TOL beyond: proved
    unreachable to the tolerance, and least squares gets no closer than POS_TOL."""
    c, P = arm
    near = SHOULDER + [REACH + 0.5 * POS_TOL, 0, 0]
    ang, _, resid = nonlinear_ik(c, "palm", near, starts=5)
    assert ang is not None and resid <= POS_TOL
    r = P.solve(near)
    assert r.outcome == "reachable", r.message
    _, t = etree_fk(BUILTIN_URDF, r.joint_angles, "palm")
    assert np.linalg.norm(t - near) <= POS_TOL and "exact target is out of reach" in r.message
    far = SHOULDER + [REACH + 2 * POS_TOL, 0, 0]
    r = P.solve(far)
    assert r.outcome == "unreachable" and f"within {POS_TOL:g} m" in r.message
    ang, _, resid = nonlinear_ik(c, "palm", far, starts=5)
    assert ang is None and POS_TOL < resid


@pytest.mark.parametrize("orientation", [False, True])
def test_per_target_programs_equal_a_fresh_build(orientation):
    """The lifted right-hand side shifted per target (exact and tolerance-ball programs) is the one a
    program built for that target from scratch has: the row bookkeeping of the target constraints."""
    c = builtin_robot()
    P = IKProblem(c, "palm", orientation=orientation)
    t = np.array([0.6, -0.1, 0.45])
    R = c.fk(dict.fromkeys(c.actuated, 0.3))["palm"][0]
    for ball in (False, True):
        prog, lifted = P._for_target(t, R, ball=ball)
        assert np.array_equal(lifted.b, prog.lift().b)
        assert np.array_equal(lifted.b, P._with_target(t, R, ball).lift().b)
    assert len(P.ball.socs) == 1 + orientation and not P.exact.socs


def test_reach_job_cross_check_never_contradicts(tmp_path):
    """job = "reach" with the least-squares cross-check on both sides of the reach limit: the answers
    agree with it and carry its residual; the result counts 0 contradictions."""
    from rexfs.robots.reach_job import run_reach

    targets = [list(SHOULDER + [REACH + k * POS_TOL, 0, 0]) for k in (0.5, 2.0)]
    doc = {"job": "reach", "reach": {"targets": targets, "nonlinear_starts": 3}, "output": {"plot": False}}
    res = run_reach(doc, str(tmp_path / "reach.toml"), tmp_path, "edge").to_dict()
    assert [a["outcome"] for a in res["answers"]] == ["reachable", "unreachable"]
    assert [a["nonlinear"]["reached"] for a in res["answers"]] == [True, False]
    assert res["answers"][1]["nonlinear"]["residual"] > POS_TOL
    assert res["tolerance"] == {"position": POS_TOL, "contradictions": 0}
