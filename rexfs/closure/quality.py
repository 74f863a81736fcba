"""The exact Q1 (Ferrari-Canny) grasp metric from the V-representation (Appendix of Dai-Majumdar-Tedrake).

Conventions: ``normals`` are *outward* unit normals; a contact force pushes *into* the object, so
each linearized friction cone has ``n_edges`` unit edges on the cone of half-angle ``atan(mu)``
around the inward normal ``-n``. Wrenches are ``(f, (p - origin) x f)`` (force in N, torque in N m).

The wrench set (eq. 22) is ``W = conv{force_bound * V_ij}``, ``V_ij = (e_ij, (p_i - o) x e_ij)``: the
wrenches resisted with total contact force ``<= force_bound``. With qhull's H-representation
``W = {w : a_k' w <= b_k}``, Q1 is the radius of the largest ball ``{w : w' Q_w w <= r^2}`` in ``W``:
``Q1 = min_k b_k / sqrt(a_k' Q_w^{-1} a_k)`` when the origin is strictly inside ``W`` (force closure
of the linearized cones), else 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..errors import InputError
from ..spatial import tangent_frame

__all__ = ["Q1Result", "friction_cone_edges", "edge_wrenches", "contact_wrenches", "q1_weight", "hull_q1",
           "q1_metric"]


def friction_cone_edges(normal, mu: float, n_edges: int) -> np.ndarray:
    """``(n_edges, 3)`` unit edges of the linearized cone around the inward normal ``-normal``."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    u, v = tangent_frame(-n)
    th = 2 * np.pi * np.arange(n_edges) / n_edges
    e = -n + mu * (np.cos(th)[:, None] * u + np.sin(th)[:, None] * v)
    return e / np.sqrt(1.0 + mu * mu)


def edge_wrenches(points, edges) -> np.ndarray:
    """``(m * k, 6)`` wrenches ``V_ij = (e_ij, p_i x e_ij)`` of eq. (22) from cone edges ``(m, k, 3)``."""
    P = np.asarray(points, float)
    E = np.asarray(edges, float)
    return np.concatenate([E, np.cross(P[:, None, :], E)], axis=2).reshape(-1, 6)


def contact_wrenches(points, normals, mu, n_edges: int = 8, origin=None) -> np.ndarray:
    """``(m * n_edges, 6)`` wrenches ``V_ij`` of eq. (22) (unit-length edges), moments about ``origin``."""
    P = np.asarray(points, float)
    N = np.asarray(normals, float)
    mus = np.broadcast_to(np.asarray(mu, float), (P.shape[0],))
    o = np.zeros(3) if origin is None else np.asarray(origin, float)
    edges = [friction_cone_edges(n, float(mu_i), n_edges) for n, mu_i in zip(N, mus)]
    return edge_wrenches(P - o, edges)


@dataclass(frozen=True)
class Q1Result:
    """``q1`` (0 unless ``origin_inside``); ``origin_inside``: origin strictly inside the wrench hull;
    ``n_facets`` of the hull (0 when it is flat); ``rank`` of the wrench vectors."""

    q1: float
    origin_inside: bool
    n_facets: int
    rank: int

    def to_dict(self) -> dict:
        return {"q1": float(self.q1), "origin_inside": bool(self.origin_inside),
                "n_facets": int(self.n_facets), "rank": int(self.rank)}


def q1_weight(Q_w=None, torque_scale: float | None = None) -> np.ndarray:
    """The weight ``Q_w`` of Q1 (identity by default), validated; ``torque_scale = rho`` (m) means
    ``Q_w = diag(1, 1, 1, rho^-2, rho^-2, rho^-2)``: a torque ``rho * F`` weighs like a force ``F``."""
    if Q_w is not None and torque_scale is not None:
        raise InputError("give Q_w or torque_scale, not both")
    if torque_scale is not None:
        if not torque_scale > 0:
            raise InputError(f"torque_scale must be > 0, got {torque_scale!r}")
        return np.diag([1.0, 1.0, 1.0] + [torque_scale ** -2] * 3)
    if Q_w is None:
        return np.eye(6)
    Q = np.asarray(Q_w, float)
    if Q.shape != (6, 6) or not np.allclose(Q, Q.T) or np.linalg.eigvalsh(Q)[0] <= 0:
        raise InputError("Q_w must be a symmetric positive definite 6x6 matrix")
    return Q


def hull_q1(V, Q_w=None, tol: float = 1e-10) -> Q1Result:
    """Exact Q1 of ``conv(V)`` for wrenches ``V`` ``(k, 6)`` (module docstring): the origin strictly
    inside (every qhull offset ``b_k > tol * max(1, max |V|)``) gives ``min_k b_k / sqrt(a_k' Q_w^-1 a_k)``;
    otherwise, or when ``V`` spans less than R^6, 0. The one Q1 of :mod:`rexfs.closure`."""
    Qinv = np.linalg.inv(q1_weight(Q_w))
    V = np.asarray(V, float)
    scale = max(1.0, float(np.abs(V).max()))
    rank = int(np.linalg.matrix_rank(V, tol=1e-9 * scale))
    if rank < 6:
        return Q1Result(0.0, False, 0, rank)  # flat hull: the origin cannot be strictly inside
    try:
        hull = ConvexHull(V)
    except QhullError:
        return Q1Result(0.0, False, 0, rank)
    a, b = hull.equations[:, :6], -hull.equations[:, 6]  # qhull: a'w + offset <= 0 inside, |a| = 1
    if not np.all(b > tol * scale):
        return Q1Result(0.0, False, len(b), rank)
    dist = b / np.sqrt(np.einsum("ki,ij,kj->k", a, Qinv, a))
    return Q1Result(float(dist.min()), True, len(b), rank)


def q1_metric(points, normals, mu, n_edges: int = 8, *, Q_w=None, torque_scale: float | None = None,
              force_bound: float = 1.0, origin=None, tol: float = 1e-10) -> Q1Result:
    """Exact Q1 of the contacts (module docstring) with ``n_edges``-edge cones; weight: :func:`q1_weight`."""
    P = np.asarray(points, float)
    N = np.asarray(normals, float)
    if P.ndim != 2 or P.shape[1] != 3 or N.shape != P.shape or len(P) == 0:
        raise InputError(f"points and normals must both be (m, 3), got {P.shape} and {N.shape}")
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(N))):
        raise InputError("points and normals must be finite")
    if n_edges < 3:
        raise InputError("a linearized cone needs n_edges >= 3")
    Q = q1_weight(Q_w, torque_scale)
    return hull_q1(force_bound * contact_wrenches(P, N, mu, n_edges, origin), Q, tol)
