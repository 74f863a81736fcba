"""Force-closure synthesis by sequential SDP (sec. 3.1) and the exact Q1 metric (Appendix)."""

import json

import numpy as np
import pytest

from rexfs.closure.shapes import CylinderSurface, EllipsoidSurface, SphereSurface
from rexfs.closure.synthesis import synthesize_closure
from rexfs.closure.quality import contact_wrenches, q1_metric


def _equator(angles_deg, r=1.0):
    a = np.radians(angles_deg)
    p = r * np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])
    return p, p / r


def _rotation(rng):
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


# ---------------------------------------------------------------------------------------------- Q1
def test_q1_even_beats_uneven():
    even = q1_metric(*_equator([0, 120, 240]), 0.5)
    uneven = q1_metric(*_equator([0, 100, 230]), 0.5)
    assert even.origin_inside and uneven.origin_inside
    assert even.q1 > uneven.q1 > 0


def test_q1_antipodal_pair_is_zero():
    r = q1_metric(*_equator([0, 180]), 0.5)
    assert r.q1 == 0.0 and not r.origin_inside and r.rank == 5  # no torque about the contact axis


def test_q1_scales_linearly_with_force_bound():
    p, n = _equator([0, 120, 240])
    assert np.isclose(q1_metric(p, n, 0.5, force_bound=2.5).q1, 2.5 * q1_metric(p, n, 0.5).q1)


def test_q1_invariant_to_rotating_all_contacts():
    rng = np.random.default_rng(4)
    p, n = _equator([0, 120, 240])
    R = _rotation(rng)
    # the cone edges' phase depends on the frame, so compare with many edges (a near-circular cone)
    assert np.isclose(q1_metric(p @ R.T, n @ R.T, 0.5, 64).q1, q1_metric(p, n, 0.5, 64).q1, rtol=2e-3)


def test_q1_is_the_min_support_value():
    """Independent of qhull's facets: Q1 <= h(u) = max_v u'v for every unit direction u."""
    rng = np.random.default_rng(5)
    p, n = _equator([0, 120, 240])
    q = q1_metric(p, n, 0.5).q1
    V = contact_wrenches(p, n, 0.5)
    u = rng.normal(size=(20000, 6))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    support = (u @ V.T).max(axis=1)
    assert support.min() >= q - 1e-12
    assert support.min() < 1.5 * q


def test_q1_torque_scale_matches_weight_matrix():
    p, n = _equator([0, 120, 240])
    Q = np.diag([1, 1, 1, 4.0, 4.0, 4.0])
    assert np.isclose(q1_metric(p, n, 0.5, torque_scale=0.5).q1, q1_metric(p, n, 0.5, Q_w=Q).q1)


# --------------------------------------------------------------------------------------- synthesis
@pytest.mark.parametrize("m", [3, 4])
def test_sphere_force_closure(m):
    r = synthesize_closure(SphereSurface(1.0), m, 0.5)
    assert r.status == "feasible", r.message
    c = r.check
    assert c["passed"] and c["surface_residual"] < 1e-6 and c["cone_min_slack"] > 0 and c["q1_linearized"] > 0
    assert np.allclose(r.contact_normals, r.contact_points)  # outward unit normals of the unit sphere
    assert np.all(np.einsum("ij,ij->i", r.contact_normals, r.forces) < 0)  # forces push inward
    assert c["equilibrium_residual"] < 1e-5 and c["min_eig_GGt"] > 1e-2 - 1e-6
    d = r.to_dict()
    assert json.loads(json.dumps(d))["status"] == "feasible" and len(d["contact_points"]) == m


def test_cylinder_and_ellipsoid_force_closure():
    cyl = CylinderSurface(1.0, 2.0)
    r = synthesize_closure(cyl, 3, 0.5)
    assert r.status == "feasible" and r.check["passed"]
    assert np.all(np.abs(r.contact_points[:, 2]) <= 1.0 + 1e-9)
    assert np.allclose(r.contact_normals[:, 2], 0.0)
    r = synthesize_closure(EllipsoidSurface((1.0, 0.8, 0.6)), 3, 0.5)
    assert r.status == "feasible" and r.check["passed"]


def test_one_contact_proved_infeasible_with_force_balance_cuts():
    # the plain relaxation does not prove it (the lifted x_i f_i stays free when f = 0) ...
    plain = synthesize_closure(SphereSurface(1.0), 1, 0.5, max_iter=3)
    assert plain.status == "unknown"
    # ... the valid cuts (sum f)_k f_l = 0 do: X_ff = 0 forces X_xf = 0, contradicting -c'f = 1
    r = synthesize_closure(SphereSurface(1.0), 1, 0.5, force_balance_cuts=True)
    assert r.status == "infeasible" and r.sdp_calls == 1 and r.bmi.certificate is not None


def test_two_contacts_are_not_proved_infeasible_but_never_feasible():
    """Two contacts can never give G full rank (no torque about their axis), but the relaxation
    is feasible, so the engine can only say 'unknown' -- it must not claim a proof."""
    for cuts in (False, True):
        r = synthesize_closure(SphereSurface(1.0), 2, 0.1, max_iter=5, force_balance_cuts=cuts)
        assert r.status == "unknown"


def test_solver_failure_is_numerical_failure(solver_status):
    solver_status("InsufficientProgress")
    r = synthesize_closure(SphereSurface(1.0), 3, 0.5)
    assert r.status == "numerical_failure" and r.check == {}
    assert r.to_dict()["status"] == "numerical_failure"


# ----------------------------------------------------------------------- linearized cones (12-14)
@pytest.mark.parametrize("cone", ["nonlinear", "linearized"])
@pytest.mark.parametrize("m", [3, 4])
def test_sphere_force_closure_both_cones(cone, m):
    r = synthesize_closure(SphereSurface(1.0), m, 0.5, cone=cone, n_edges=4)
    assert r.status == "feasible", r.message
    c = r.check
    assert c["passed"] and c["surface_residual"] < 1e-6 and c["cone_min_slack"] > 0 and c["q1_linearized"] > 0
    assert np.all(np.einsum("ij,ij->i", r.contact_normals, r.forces) < 0)
    if cone == "linearized":
        assert r.cone_edges.shape == (m, 4, 3)
        assert c["linearized_cone_min_slack"] > 0 and c["cone_axis_error"] < 1e-4
        # edges are unit, point into the object, at the friction angle from the inward normal
        cosang = -np.einsum("ijk,ik->ij", r.cone_edges, r.contact_normals)
        assert np.allclose(np.linalg.norm(r.cone_edges, axis=2), 1.0)
        assert np.allclose(cosang, 1 / np.sqrt(1.25), atol=1e-6)
        assert json.loads(json.dumps(r.to_dict()))["cone"] == "linearized"
    else:
        assert r.cone_edges is None


def test_quaternion_rotation_is_a_rotation():
    from rexfs.closure.synthesis import C0, template_cone_edges
    from rexfs.spatial import quat_rotation
    rng = np.random.default_rng(1)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    R = quat_rotation(q)
    assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    E0 = template_cone_edges(0.5, 6)
    assert np.allclose(-(C0 @ E0), 1 / np.sqrt(1.25))  # edges around the inward axis -c_0


def test_bad_cone_rejected():
    from rexfs.errors import InputError
    with pytest.raises(InputError):
        synthesize_closure(SphereSurface(1.0), 3, 0.5, cone="pyramid")
    with pytest.raises(InputError):
        synthesize_closure(SphereSurface(1.0), 3, 0.5, cone="linearized", n_edges=2)
