"""rexfs.spatial against scipy's Rotation (to 1e-12), against the tangent-frame copies it replaced (bit for bit: downstream cone edges depend on them), and identities."""

import numpy as np
from scipy.spatial.transform import Rotation

from rexfs.bmi import Expr
from rexfs.spatial import (axis_angle, quat_from_matrix, quat_mul, quat_rotation, rotvec_matrix, rpy_matrix, skew,
                           tangent_frame)

RNG = np.random.default_rng(11)


def _unit(rows):
    v = RNG.standard_normal((rows, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _unit_vectors():
    """Random directions plus the axes and directions at the helper switch ``|a_x| = 0.9``."""
    x = np.array([0.9, -0.9, 0.8999999])
    edge = np.column_stack([x, np.sqrt(1 - x * x), np.zeros(3)])
    return np.vstack([_unit(200), np.eye(3), -np.eye(3), edge])


# the copies rexfs.spatial replaced (closure/quality, closure/q1_sos, refine/trust_region, problem/wrench_set,
# viz/plots; robots/chain; closure/q1_sos's Rodrigues), kept here as the reference
def _old_tangent_frame(a):
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(a, u)


def _old_axis_angle(axis, theta):
    a = np.asarray(axis, float)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * (K @ K)


def _old_rotation(w):
    th = float(np.linalg.norm(w))
    if th < 1e-15:
        return np.eye(3)
    k = np.asarray(w, float) / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * (K @ K)


def _old_rpy(r, p, y):
    cr, sr, cp, sp_, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp_ * sr - sy * cr, cy * sp_ * cr + sy * sr],
                     [sy * cp, sy * sp_ * sr + cy * cr, sy * sp_ * cr - cy * sr],
                     [-sp_, cp * sr, cp * cr]])


def _quats(n=50):
    q = RNG.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_tangent_frame_is_todays_choice_and_a_right_handed_orthonormal_frame():
    for a in _unit_vectors():
        u, v = tangent_frame(a)
        u0, v0 = _old_tangent_frame(a)
        np.testing.assert_array_equal(u, u0)  # bit for bit: the frame orients the linearized cones
        np.testing.assert_array_equal(v, v0)
        F = np.column_stack([a, u, v])
        assert np.allclose(F.T @ F, np.eye(3), atol=1e-14)
        assert np.isclose(np.linalg.det(F), 1.0)
        assert np.allclose(np.cross(a, u), v, atol=1e-15)


def test_skew_is_the_cross_product_on_numbers_and_expressions():
    for a, b in zip(_unit(20), _unit(20)):
        assert skew(a).dtype == float
        np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-15)
        np.testing.assert_array_equal(skew(a), -skew(a).T)
    x = np.array([Expr.var(0), Expr.var(1), Expr.var(2)], dtype=object)
    S = skew(x)
    assert S.dtype == object and all(isinstance(e, Expr) for e in S.ravel())
    val = np.array([0.3, -1.2, 2.0])
    np.testing.assert_allclose([[e.value(val) for e in row] for row in S], skew(val), atol=0)


def test_rotations_are_todays_formulas_and_scipys_rotations():
    for axis, theta in zip(_unit(50), RNG.uniform(-2 * np.pi, 2 * np.pi, 50)):
        R = axis_angle(axis, theta)
        np.testing.assert_array_equal(R, _old_axis_angle(axis, theta))
        np.testing.assert_array_equal(rotvec_matrix(axis * theta), _old_rotation(axis * theta))
        np.testing.assert_allclose(R, Rotation.from_rotvec(axis * theta).as_matrix(), atol=1e-12)
    for theta in (0.0, 1e-16, 1e-9, np.pi, -np.pi):
        np.testing.assert_allclose(rotvec_matrix([0.0, theta, 0.0]),
                                   Rotation.from_rotvec([0.0, theta, 0.0]).as_matrix(), atol=1e-12)
    for r, p, y in RNG.uniform(-np.pi, np.pi, (50, 3)):
        R = rpy_matrix(r, p, y)
        np.testing.assert_array_equal(R, _old_rpy(r, p, y))
        np.testing.assert_allclose(R, Rotation.from_euler("xyz", [r, p, y]).as_matrix(), atol=1e-12)
        Rz, Ry, Rx = (axis_angle(e, t) for e, t in zip(np.eye(3)[::-1], (y, p, r)))
        np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-12)


def test_quaternions_against_scipy():
    for q in _quats():
        R = quat_rotation(q)
        np.testing.assert_allclose(R, Rotation.from_quat(q, scalar_first=True).as_matrix(), atol=1e-12)
        np.testing.assert_allclose(quat_rotation(2.0 * q), 4.0 * R, atol=1e-12)  # homogeneous quadratic
        assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1)
        q2 = quat_from_matrix(R)
        np.testing.assert_allclose(q2, Rotation.from_matrix(R).as_quat(scalar_first=True, canonical=True), atol=1e-12)
        assert q2[0] >= 0 and np.allclose(quat_rotation(q2), R)
    for R in (np.eye(3), axis_angle([1.0, 0, 0], np.pi), rpy_matrix(0, np.pi / 2, 2.0943951)):  # trace <= 0 too
        q = quat_from_matrix(R)
        np.testing.assert_allclose(quat_rotation(q), R, atol=1e-12)
        ref = Rotation.from_matrix(R).as_quat(scalar_first=True, canonical=True)
        assert np.allclose(q, ref, atol=1e-12) or np.allclose(q, -ref, atol=1e-12)  # w = 0: both signs canonical


def test_quat_mul_is_rotation_composition_on_numbers_and_expressions():
    for q, r in zip(_quats(10), _quats(10)):
        np.testing.assert_allclose(quat_rotation(quat_mul(q, r)), quat_rotation(q) @ quat_rotation(r), atol=1e-12)
    z = np.array([Expr.var(i) for i in range(4)], dtype=object)
    q, r = _quats(2)
    prod = quat_mul(z, r)
    assert prod.dtype == object and all(e.degree == 1 for e in prod)  # linear in the unknown quaternion
    np.testing.assert_allclose([e.value(q) for e in prod], quat_mul(q, r), atol=1e-15)
    R = quat_rotation(z)
    assert R.dtype == object and all(e.degree == 2 for e in R.ravel())
    np.testing.assert_allclose([[e.value(q) for e in row] for row in R], quat_rotation(q), atol=1e-15)
