"""Support values sigma_i(y): the dual bound behind the fast certified search.

For a dual vector ``y`` (in wrench space, R^3 in 2D / R^6 in 3D) and candidate i let
``g_i(y) = G_i^T y`` (3D: ``y_f + y_m x (p_i - p_o)``; 2D: ``(y_fx - r_y y_m, y_fy + r_x y_m)``) and

    sigma_i(y) = max { g_i . f : f in the friction cone of i, |f| <= 1 }.

Summing ``g_i . f_i = -w . y`` over the contacts of a combination N that balances ``w`` gives, for
every y, ``rho_{N,w} >= (-w . y) / S_N(y)`` with ``S_N(y) = sum_{i in N} sigma_i(y)``, and
``rho_N >= h(y) / S_N(y)`` with ``h(y) = max_j (-w_j . y)``; when ``S_N(y) = 0 < h(y)`` no force
balances the worst vertex (an infeasibility certificate). Strong duality makes the bound exact at
Subproblem 2's dual (see :mod:`rexfs.search.subproblems` for the sign of ``y``).

Each contact model gives sigma in closed form (``ContactModel.support``, :mod:`rexfs.problem.contacts`):
for Coulomb point contacts ``|g|`` inside the cone, else ``|g| cos(angle - atan mu)`` floored at 0;
a model whose value is only an upper bound (the soft finger's) keeps the bound valid, if not exact.
"""

from __future__ import annotations

import numpy as np

from ..problem.grasp_map import GraspMap
from .kernels import lever_arms


def support_values(data: GraspMap, Y: np.ndarray) -> np.ndarray:
    """sigma (n, K) for every candidate of ``data`` and every row of ``Y`` (K, D)."""
    Y = np.ascontiguousarray(np.atleast_2d(np.asarray(Y, dtype=float)))
    c = data.candidates
    g = lever_arms(Y, np.ascontiguousarray(c.points - data.origin, dtype=float))  # (n, K, d)
    return data.model.support(g, -c.normals, c.mu, Y[:, data.dim:])
