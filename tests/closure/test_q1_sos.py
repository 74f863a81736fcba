"""SOS lower bound of Q1 (eq. 28a-b) and its maximization on a sphere (Algorithm 2, sec. 4.3)."""

import numpy as np
import pytest

from rexfs.errors import InputError
from rexfs.closure.q1_sos import (build_contact_bmi, grasp_plane_angles, optimize_sphere_grasp, sos_q1_bound,
                          sphere_wrenches)
from rexfs.closure.quality import contact_wrenches, hull_q1, q1_metric


def _equator(deg):
    a = np.radians(deg)
    p = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])
    return p, p


@pytest.mark.parametrize("deg,n_edges", [([0, 120, 240], 4), ([0, 100, 230], 6), ([0, 60, 150], 4)])
def test_sos_bound_below_exact_and_tight(deg, n_edges):
    p, n = _equator(deg)
    V = contact_wrenches(p, n, 0.5, n_edges)
    s = sos_q1_bound(V)
    q = q1_metric(p, n, 0.5, n_edges).q1
    assert s.status == "optimal" and s.residual < 1e-7
    assert np.isclose(hull_q1(V).q1, q)
    assert s.r <= q + 1e-7
    assert s.r >= 0.85 * q  # observed: within 10 % (gap largest at the even grasp)


def test_sos_bound_weighted_and_rotation_invariant():
    p, n = _equator([0, 100, 230])
    Qw = np.diag([1, 1, 1, 4, 4, 4.0])
    V = contact_wrenches(p, n, 0.5, 4)
    s = sos_q1_bound(V, Qw)
    assert 0 < s.r <= hull_q1(V, Qw).q1 + 1e-7
    Q, _ = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))
    R = Q if np.linalg.det(Q) > 0 else -Q
    VR = np.hstack([V[:, :3] @ R.T, V[:, 3:] @ R.T])  # rotating the grasp rotates forces and torques
    assert np.isclose(sos_q1_bound(VR, Qw).r, s.r, rtol=1e-5)


def test_sos_bound_not_positive_without_closure():
    p, n = _equator([0, 180])  # antipodal pair: no torque about the contact axis, Q1 = 0
    s = sos_q1_bound(contact_wrenches(p, n, 0.5, 4))
    assert hull_q1(contact_wrenches(p, n, 0.5, 4)).q1 == 0.0
    assert s.r <= 1e-6


def test_bad_inputs():
    with pytest.raises(InputError):
        sos_q1_bound(np.zeros((3, 5)))
    with pytest.raises(InputError):
        sos_q1_bound(np.ones((3, 6)), Q_w=-np.eye(6))


def test_contact_bmi_raises_r_from_step1():
    """Step 2 (L2 fixed, contacts free) finds a point with a larger r than step 1."""
    p, _ = _equator([0, 60, 150])
    from rexfs.spatial import tangent_frame
    U, W = map(np.array, zip(*(tangent_frame(c) for c in p)))
    V = sphere_wrenches(p, U, W, 0.5, 4)
    s = sos_q1_bound(V)
    prog, r, cvars = build_contact_bmi(s.G, None, 3, 0.5, 4)
    from rexfs.bmi import solve_bmi
    res = solve_bmi(prog, objective_weight=10.0, max_iter=8, tol=1e-4, feas_tol=1e-4, randomize=False)
    assert res.x is not None and res.x[0] > s.r  # relaxation + rounding moves r up


def _check_history(res):
    sos = np.array([x.sos_bound for x in res.history])
    ex = np.array([x.exact_q1 for x in res.history])
    assert np.all(np.diff(sos) > 0)                 # accepted moves raise the certified bound
    assert np.all(sos <= ex + 1e-6)                 # every bound is below the exact Q1 of its grasp
    assert np.allclose(np.linalg.norm(res.points, axis=1), 1.0)
    U, W = res.frames
    assert np.allclose(np.einsum("ij,ij->i", U, res.points), 0, atol=1e-9)
    assert np.allclose(np.cross(res.points, U), W, atol=1e-9)
    return sos


def test_sphere_three_contacts_spread_to_120_degrees():
    """Joint steps reach the even grasp (its exact Q1 and SOS bound, computed independently)."""
    p, _ = _equator([0, 60, 150])
    res = optimize_sphere_grasp(p, 0.5, 4)
    sos = _check_history(res)
    ang = grasp_plane_angles(res.points)
    assert np.all(np.abs(ang - 120.0) < 0.5), ang
    from rexfs.spatial import tangent_frame
    even, _ = _equator([0, 120, 240])
    U, W = map(np.array, zip(*(tangent_frame(c) for c in even)))
    V = sphere_wrenches(even, U, W, 0.5, 4)
    assert res.exact_q1 == pytest.approx(hull_q1(V).q1, rel=1e-3)
    assert sos[-1] == pytest.approx(sos_q1_bound(V).r, rel=1e-3)
    assert "converged" in res.message and res.status == "feasible"


def test_sphere_alternation_moves_up_monotonically():
    """Algorithm 2 (a few moves): monotone, certified, moving toward the even grasp."""
    p, _ = _equator([0, 60, 150])
    res = optimize_sphere_grasp(p, 0.5, 4, method="alternation", max_outer=4)
    sos = _check_history(res)
    assert len(sos) == 5 and sos[-1] > 3 * sos[0] and res.status == "feasible"
    with pytest.raises(InputError):
        optimize_sphere_grasp(p, 0.5, 4, method="bisection")
