"""Nonlinear IK by bounded least squares (scipy's dogleg with rectangular trust regions, ``dogbox``),
from random starts: the gradient-based peer of the BMI formulation in the reachability cross-check.
It can find angles, never prove that none exist.

``dogbox``, not the default trust-region reflective: at the edge of the reach (a singular Jacobian,
a residual that cannot vanish) scipy 1.17's ``trf`` reached the tolerance from 11 of 30 random
starts in 100 evaluations, ``dogbox`` from 15 in 50, in a third of the time (random reachable
targets: 23 against 26 of 30)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from .chain import Chain
from .ik import POS_TOL

__all__ = ["nonlinear_ik"]


def nonlinear_ik(chain: Chain, link: str, target, *, starts: int = 5, seed: int = 0, tol: float = POS_TOL):
    """``(angles or None, starts used, residual)``: joint angles on the root path of ``link`` (within
    limits) putting its origin within ``tol`` m of ``target`` (default :data:`~rexfs.robots.ik.POS_TOL`,
    the tolerance of the BMI's ``reachable`` and ``unreachable``, so a found posture and a proof of
    unreachability can never both hold), from up to ``starts`` uniform random starts; ``residual`` is
    the smallest distance (m) reached over the starts used."""
    joints = chain.path_to(link)
    chain = Chain(chain.urdf, chain.name, chain.root, joints, (chain.root, *(j.child for j in joints)))  # path only
    names = [j.name for j in joints if j.kind == "revolute"]
    lo = np.array([chain.joint(n).lower for n in names])
    hi = np.array([chain.joint(n).upper for n in names])
    t = np.asarray(target, float)
    rng = np.random.default_rng(seed)

    revolute = [j for j in joints if j.kind == "revolute"]

    def residual(a):
        return chain.fk(dict(zip(names, a)))[link][1] - t

    def jacobian(a):  # column i: axis_i x (p_link - o_i), all in world (the axis is fixed by its own turn)
        poses = chain.fk(dict(zip(names, a)))
        p = poses[link][1]
        return np.column_stack([np.cross(poses[j.child][0] @ j.axis, p - poses[j.child][1]) for j in revolute])

    best = np.inf
    for k in range(starts):
        a0 = rng.uniform(lo, hi)
        sol = least_squares(residual, a0, jac=jacobian, bounds=(lo, hi), method="dogbox",
                            xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=50)
        err = float(np.linalg.norm(residual(sol.x)))
        best = min(best, err)
        if err <= tol:
            return dict(zip(names, map(float, sol.x))), k + 1, err
    return None, starts, best
