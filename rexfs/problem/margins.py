"""Certified margins: the robust problem whose optimum holds for every friction coefficient, contact
normal and required wrench within the margins of the nominal ones.

:func:`robust` turns the nominal :class:`~rexfs.problem.grasp_problem.GraspProblem` into the one the
search solves (and ``rexfs verify`` re-derives from the resolved config); every search method, the
certificate and the verifier then see an ordinary problem. With all margins 0 it is the nominal problem
itself (same digest).

Friction margin ``f`` (``[grasp] friction_margin``, in [0, 1)): the grasp must hold for every
``mu'`` in ``[mu (1 - f), mu]``. The friction cones are nested in mu,
``F(mu') = {|f_t| <= mu' f_n} subset F(mu)`` for ``mu' <= mu``, so forces that balance W_R inside
the smallest cone balance it inside every other: the worst case is ``mu' = mu (1 - f)``, and solving
with it is exact (no larger set of forces is admissible for all mu' at once). A soft finger's cone
``||(f_t, (mu / mu_t) tau)|| <= mu f_n`` is nested in (mu, mu_t) scaled together, so its torsional
coefficient ``mu_t`` is scaled by ``1 - f`` too.

Normal tolerance ``tol`` (``[grasp] normal_tolerance_deg``, in [0, 90), point contacts): the grasp
must hold for every contact normal within angle ``tol`` of the given one. A point contact's cone is
the set of forces within angle ``alpha = atan(mu')`` of the inward normal. The intersection of the
cones of half-angle alpha around every axis ``a`` with ``angle(a, n) <= tol`` is the cone of
half-angle ``alpha - tol`` around n (empty but the ray along n when ``alpha <= tol``):

* inside: a force at angle ``beta <= alpha - tol`` from n is at angle
  ``<= beta + angle(a, n) <= alpha`` from every such a (triangle inequality on angles);
* tight: for a force at angle ``beta > alpha - tol`` from n, the axis a tilted by tol from n along
  the great circle through n and the force, away from the force, is at angle ``beta + tol > alpha``
  from it (``beta + tol <= pi`` since ``alpha, tol < pi/2``): the force leaves that cone.

So the robust coefficient is exact: ``mu_eff = tan(atan(mu (1 - f)) - tol)`` (eq. 3 with mu_eff).
At ``atan(mu (1 - f)) = tol`` the intersection is the normal ray: ``mu_eff = 0``, a frictionless-like
point contact pushing along its normal only, kept as a point contact with ``mu_eff = 0``. Below it
the intersection is ``{0}`` (the cones of two axes ``2 tol`` apart are disjoint but for the apex): such
a candidate can carry no force at all under the tolerance, and a normal ray would certify what does
not hold, so the tolerance is refused naming the candidate. The same holds in 2D (wedges, angles in
the plane). A soft finger's torsion axis moves with the normal, so the intersection is no longer a
soft-finger cone: a tolerance is refused there; a frictionless contact (a ray) has no cone to shrink:
refused as well.

Load margin ``l`` (``[task] load_margin``, >= 0): the grasp must balance every wrench of
``(1 + l) W_R``, the polytope of wrenches scaled about its moment origin (the wrench vectors scaled,
not the positions). The set of wrenches the chosen contacts balance with forces of at most rho in
their cones is convex, so balancing the scaled vertices balances the whole scaled polytope and every
W_R inside it (the proof under eq. 8); by the homogeneity of the cones the optimum is exactly
``(1 + l)`` times the nominal rho at the same contacts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Margins:
    """The certified margins: ``friction`` (relative loss of mu, in [0, 1)), ``load`` (relative growth
    of W_R, >= 0), ``normal_tolerance_deg`` (degrees, in [0, 90))."""

    friction: float = 0.0
    load: float = 0.0
    normal_tolerance_deg: float = 0.0

    def __post_init__(self):
        if not 0 <= self.friction < 1:
            raise InputError(f"must lie in [0, 1), got {self.friction!r}", field="grasp.friction_margin")
        if not self.load >= 0:
            raise InputError(f"must be >= 0, got {self.load!r}", field="task.load_margin")
        if not 0 <= self.normal_tolerance_deg < 90:
            raise InputError(f"must lie in [0, 90), got {self.normal_tolerance_deg!r}",
                             field="grasp.normal_tolerance_deg")

    @property
    def zero(self) -> bool:
        return self == Margins()

    def effective_mu(self, mu) -> np.ndarray:
        """``tan(atan(mu (1 - friction)) - tol)`` (module docstring); InputError where
        ``atan(mu (1 - friction)) < tol`` (the candidate can carry no force)."""
        worst = np.asarray(mu, dtype=float) * (1 - self.friction)
        if self.normal_tolerance_deg == 0:
            return worst
        slack = np.arctan(worst) - math.radians(self.normal_tolerance_deg)
        if (slack < 0).any():
            k = int(np.argmax(slack < 0))
            raise InputError(f"{self.normal_tolerance_deg:g} degrees exceeds the friction angle "
                             f"atan(mu (1 - friction_margin)) = {math.degrees(np.arctan(worst[k])):.4g} degrees of "
                             f"{int((slack < 0).sum())} candidate(s) (first: {k}): such a contact can carry no "
                             "force for every normal within the tolerance", field="grasp.normal_tolerance_deg")
        return np.tan(slack)

    def to_dict(self, robust_problem) -> dict:
        """result.json's ``margins``: the three values and the range of the effective mu."""
        mu = robust_problem.candidates.mu
        return {"friction": self.friction, "load": self.load, "normal_tolerance_deg": self.normal_tolerance_deg,
                "mu_effective": [float(mu.min()), float(mu.max())]}


def robust(problem, margins: Margins):
    """The robust problem of the nominal ``problem`` under ``margins`` (module docstring): every
    candidate's mu replaced by :meth:`Margins.effective_mu` (frictionless contacts: unchanged), W_R
    scaled by ``1 + load`` about its origin. All margins 0: ``problem`` itself."""
    if margins.zero:
        return problem
    contact = problem.contact
    if margins.normal_tolerance_deg > 0 and contact.kind != "point":
        why = ("the torsion axis moves with the normal, so the robust set is no soft-finger cone"
               if contact.torsion else "a frictionless contact's force ray has no cone to shrink")
        raise InputError(f"applies to point contacts only, not {contact.kind!r}: {why}",
                         field="grasp.normal_tolerance_deg")
    c, W = problem.candidates, problem.wrench_set
    if contact.kind != "frictionless":
        c = c.with_mu(margins.effective_mu(c.mu))
    if contact.torsion and margins.friction > 0:
        contact = replace(contact, torsional_mu=contact.torsional_mu * (1 - margins.friction))
    if margins.load > 0:
        W = W.scaled(1 + margins.load)
    return replace(problem, candidates=c, wrench_set=W, contact=contact)
