"""Spatial math shared by every module: tangent frames, skew matrices, quaternions and rotations.

Conventions: vectors are 3-vectors in one frame; quaternions are ``(w, x, y, z)`` (scalar first,
Hamilton product); ``R(q)`` is the rotation matrix of a unit ``q``; roll-pitch-yaw is URDF's
fixed-axis ``R = Rz(yaw) Ry(pitch) Rx(roll)``; angles in radians.

Two kinds of functions:

* numeric, on float arrays: :func:`tangent_frame`, :func:`axis_angle`, :func:`rotvec_matrix`,
  :func:`rpy_matrix`, :func:`quat_from_matrix`;
* polynomial, on numbers *or* object arrays of :class:`rexfs.bmi.Expr` (what the BMI programs of
  :mod:`rexfs.closure.synthesis` and :mod:`rexfs.robots.ik` are built of): :func:`skew`,
  :func:`quat_mul` and :func:`quat_rotation` (entries homogeneous quadratics in ``q``).

All are written out rather than taken from scipy's ``Rotation`` (tests/test_spatial.py checks them
against it to 1e-12): its last bits differ, and results that rest on an iterative solver near a
singularity -- the least-squares IK at full arm stretch -- change with them. Only numpy is imported, so
any module may use this one at no import cost.
"""

from __future__ import annotations

import numpy as np

__all__ = ["tangent_frame", "skew", "axis_angle", "rotvec_matrix", "rpy_matrix", "quat_mul", "quat_rotation",
           "quat_from_matrix"]


# ------------------------------------------------------------------------------------------ numeric
def tangent_frame(a) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangents ``(u, v)`` of the unit vector ``a``: ``u = a x h / |a x h|`` with the helper axis
    ``h = e_x`` (``e_y`` when ``|a_x| >= 0.9``) and ``v = a x u``, so ``(a, u, v)`` is a right-handed
    orthonormal frame. The choice is part of the results: it orients every linearized friction cone
    built from it (cone edges ``-n + mu (cos t u + sin t v)``)."""
    a = np.asarray(a, float)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(a, u)


def axis_angle(axis, theta) -> np.ndarray:
    """Rotation matrix of ``theta`` about the unit ``axis`` (Rodrigues: ``I + sin K + (1 - cos) K^2``,
    ``K = [axis]_x``)."""
    K = skew(np.asarray(axis, float))
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * (K @ K)


def rotvec_matrix(w) -> np.ndarray:
    """Rotation matrix of the rotation vector ``w`` (axis times angle); the identity below 1e-15 rad."""
    theta = float(np.linalg.norm(w))
    return np.eye(3) if theta < 1e-15 else axis_angle(np.asarray(w, float) / theta, theta)


def rpy_matrix(roll, pitch, yaw) -> np.ndarray:
    """URDF's roll-pitch-yaw: ``Rz(yaw) Ry(pitch) Rx(roll)`` (fixed axes x, y, z)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def quat_from_matrix(R) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of the rotation matrix ``R`` (Shepperd's method)."""
    R = np.asarray(R, float)
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        v = np.zeros(3)
        v[i] = 0.25 * s
        v[j] = (R[j, i] + R[i, j]) / s
        v[k] = (R[k, i] + R[i, k]) / s
        q = [(R[k, j] - R[j, k]) / s, *v]
    q = np.asarray(q, float)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


# ------------------------------------------------------------------ polynomial (numbers or Expr arrays)
def _dtype(*arrays):
    return object if any(np.asarray(a).dtype == object for a in arrays) else float


def skew(v) -> np.ndarray:
    """``[v]_x``, the matrix with ``[v]_x b = v x b``."""
    dtype = _dtype(v)
    z = 0.0 * v[0] if dtype is object else 0.0  # an expression zero keeps every entry an Expr
    return np.array([[z, -v[2], v[1]], [v[2], z, -v[0]], [-v[1], v[0], z]], dtype=dtype)


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product ``a (x) b`` of quaternions ``(w, x, y, z)``: ``R(a (x) b) = R(a) R(b)``."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], dtype=_dtype(a, b))


def quat_rotation(q) -> np.ndarray:
    """``R(q)`` with entries homogeneous quadratics in ``q = (w, x, y, z)``: the rotation matrix
    when ``|q| = 1``, ``|q|^2`` times it otherwise."""
    w, x, y, z = q
    return np.array([[w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z]],
                    dtype=_dtype(q))
