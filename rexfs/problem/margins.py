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

Position tolerance ``d`` (``[grasp] position_tolerance``, metres, point contacts, criterion ``max``):
the grasp must hold however each finger lands on the surface within distance ``d`` of its candidate
point ``p_i`` (``|p_i' - p_i| <= d``, which contains every landing within geodesic distance d). This is
certified by a *sound bound*, not exactly. Two things change when finger i lands at ``p_i' = p_i +
delta_i``:

* its normal: the surface normal at ``p_i'`` is within ``s_i`` of ``n_i``, the candidate's *normal
  spread* within d: the largest angle between ``n_i`` and the normals of the surface pieces within
  distance d of ``p_i`` (:func:`normal_spread_deg`: mesh triangles, polygon edges; at an edge or a
  corner the admissible normals are the spherical convex hull of its faces' normals, and as the
  angle's sublevel sets around ``n_i`` below 90 degrees are convex caps, the faces' normals give
  the largest angle). With the normal tolerance ``tol`` the true normal is within ``tol + s_i`` of
  ``n_i`` (triangle inequality), so the cone of half-angle ``atan(mu (1 - f)) - tol - s_i`` (the
  exact reduced cone above) lies in the friction cone at every landing point;
* its moment arm: ``G(p_i') f = G(p_i) f + (0, delta_i x f)``, and ``|sum_i delta_i x f_i| <=
  sum_i d |f_i| <= m d rho`` (Euclidean norm; in 2D the scalar moment).

Enlarge the wrench set by the moment box ``E = {(0, e): |e|_inf <= h}``, ``h = m d R`` (it contains
the ball of radius h): ``W' = W_R + E``, vertices ``w_j + (0, e_k)`` for the 2 (2D) or 8 (3D)
corners e_k, with R a *force bound* (``[grasp] position_force_bound``, N). Claim: if the nominal
points, with the reduced cones, balance every wrench of W' with forces ``|f_i| <= rho`` and
``rho <= R``, then for every landing (``|delta_i| <= d``, normals as above) every w in W_R is
balanced at the landing points by forces ``|f_i| <= rho`` in the landing points' friction cones.
Proof: fix the delta_i and w. For e in E let ``F(e)`` be the forces in the reduced cones with
``|f_i| <= rho`` that balance ``w + (0, e)`` at the nominal points: non-empty (``w + (0, e)`` is in
W'), convex and compact, and its graph over E is closed (all constraints are closed and convex
in (e, f) jointly). The set-valued map ``e -> {sum_i delta_i x f_i : f in F(e)}`` sends E into
itself (the moment is at most ``m d rho <= m d R = h`` in Euclidean, hence in the max norm) and has
convex compact values and a closed graph, so by Kakutani's theorem it has a fixed point
``e* = sum_i delta_i x f_i`` with f in F(e*): then ``sum_i G(p_i') f_i = sum_i G(p_i) f_i + (0, e*)
= -w``. The forces lie in the reduced cones, hence in the landing points' cones. Box corners 2D:
h = m d R exactly the moment interval; 3D: the box's corners are sqrt(3) h away (the price of a
polytope outside the ball), and ``sum_i |f_i| <= m rho`` is tight only when every finger is at rho.

R: the certified rho must not exceed it, and rho grows with R (W' grows). :func:`force_bound`
iterates ``R_0 = 0``, ``R_{k+1} = (1 + SLACK) rho(R_k)`` (each a search of the robust problem; or the
fixed point of the secant through the last two ``(R, rho(R))`` where it lies beyond ``rho(R_k)``)
until ``rho(R_k) (1 + BOUND_TOL) <= R_k``: the sequence increases to the fixed point of
``R = (1 + SLACK) rho(R)`` when the torque box's effect ``m d`` x (rho's growth per unit moment) is
below 1, and stops there; otherwise it ends in an InputError after ``MAX_STEPS``. Only the stopping
test matters for soundness: any R with ``rho(R) <= R`` certifies. The final robust
problem is recorded with R (``rexfs verify`` checks the claimed ``rho (1 + BOUND_TOL) <= R``).
The answer is the optimum of this conservative problem: a grasp certified to hold under every
landing with forces <= rho, rho an upper bound of the true robust value of its contacts (for the
box and the triangle inequality ``sum |delta_i x f_i| <= m d rho``), and the combination optimal for
the bound, not necessarily for the exact robust problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError
from .wrench_set import WrenchSet

SLACK = 1e-3  # R_{k+1} = (1 + SLACK) rho(R_k): the force bound's overshoot of the certified rho
BOUND_TOL = 1e-6  # rho (1 + BOUND_TOL) <= R: the certified value's accuracy (rexfs verify's VALUE_TOL)
MAX_STEPS = 30
ON_SURFACE = 1e-7  # a candidate farther from the surface than this (times its size) is refused


@dataclass(frozen=True)
class Margins:
    """The certified margins: ``friction`` (relative loss of mu, in [0, 1)), ``load`` (relative growth
    of W_R, >= 0), ``normal_tolerance_deg`` (degrees, in [0, 90)); ``position_tolerance`` (d, the
    problem's length unit, >= 0) with, per candidate, its ``normal_spread_deg`` within d (degrees;
    :func:`normal_spread_deg`) and the ``force_bound`` R (the problem's force unit; :func:`force_bound`)."""

    friction: float = 0.0
    load: float = 0.0
    normal_tolerance_deg: float = 0.0
    position_tolerance: float = 0.0
    normal_spread_deg: tuple = ()
    force_bound: float = 0.0

    def __post_init__(self):
        if not 0 <= self.friction < 1:
            raise InputError(f"must lie in [0, 1), got {self.friction!r}", field="grasp.friction_margin")
        if not self.load >= 0:
            raise InputError(f"must be >= 0, got {self.load!r}", field="task.load_margin")
        if not 0 <= self.normal_tolerance_deg < 90:
            raise InputError(f"must lie in [0, 90), got {self.normal_tolerance_deg!r}",
                             field="grasp.normal_tolerance_deg")
        if not self.position_tolerance >= 0:
            raise InputError(f"must be >= 0, got {self.position_tolerance!r}", field="grasp.position_tolerance")
        if not all(0 <= s <= 180 for s in self.normal_spread_deg):
            raise InputError("every spread must lie in [0, 180] degrees", field="grasp.position_normal_spread_deg")
        if not self.force_bound >= 0:
            raise InputError(f"must be >= 0, got {self.force_bound!r}", field="grasp.position_force_bound")

    @property
    def zero(self) -> bool:
        return self == Margins()

    def effective_mu(self, mu) -> np.ndarray:
        """``tan(atan(mu (1 - friction)) - tol)`` (module docstring); InputError where
        ``atan(mu (1 - friction)) < tol`` (the candidate can carry no force)."""
        worst = np.asarray(mu, dtype=float) * (1 - self.friction)
        spread = np.asarray(self.normal_spread_deg, dtype=float)
        if self.normal_tolerance_deg == 0 and not spread.any():
            return worst
        tol = (np.radians(self.normal_tolerance_deg + spread) if spread.any()
               else math.radians(self.normal_tolerance_deg))
        slack = np.arctan(worst) - tol
        if (slack < 0).any():
            k = int(np.argmax(slack < 0))
            what, field = ((f"the normal tolerance plus the normal spread within the position tolerance "
                            f"({self.normal_tolerance_deg:g} + {spread[k]:.4g} degrees at candidate {k})",
                            "grasp.position_tolerance") if spread.any() else
                           (f"{self.normal_tolerance_deg:g} degrees", "grasp.normal_tolerance_deg"))
            raise InputError(f"{what} exceeds the friction angle "
                             f"atan(mu (1 - friction_margin)) = {math.degrees(np.arctan(worst[k])):.4g} degrees of "
                             f"{int((slack < 0).sum())} candidate(s) (first: {k}): such a contact can carry no "
                             "force for every normal within the tolerance", field=field)
        return np.tan(slack)

    def to_dict(self, robust_problem) -> dict:
        """result.json's ``margins``: the three values and the range of the effective mu."""
        mu = robust_problem.candidates.mu
        out = {"friction": self.friction, "load": self.load, "normal_tolerance_deg": self.normal_tolerance_deg,
               "mu_effective": [float(mu.min()), float(mu.max())]}
        if self.position_tolerance > 0:
            out |= {"position_tolerance": self.position_tolerance, "position_force_bound": self.force_bound,
                    "normal_spread_deg_max": max(self.normal_spread_deg, default=0.0),
                    "position_bound": "sound (conservative), module rexfs.problem.margins"}
        return out


def robust(problem, margins: Margins):
    """The robust problem of the nominal ``problem`` under ``margins`` (module docstring): every
    candidate's mu replaced by :meth:`Margins.effective_mu` (frictionless contacts: unchanged), W_R
    scaled by ``1 + load`` about its origin, then (position tolerance) plus the moment box of half-width
    ``m d R``. All margins 0: ``problem`` itself."""
    if margins.zero:
        return problem
    contact = problem.contact
    for value, field in ((margins.normal_tolerance_deg, "grasp.normal_tolerance_deg"),
                         (margins.position_tolerance, "grasp.position_tolerance")):
        if value > 0 and not contact.robust_normals:
            why = ("the torsion axis moves with the normal, so the robust set is no soft-finger cone"
                   if contact.torsion else "its force set is no friction cone to shrink")
            raise InputError(f"applies to contact models with a robust form (point contacts), not {contact.kind!r}: "
                             f"{why}", field=field)
    if margins.position_tolerance > 0 and not margins.force_bound > 0:
        raise InputError("needs its force bound grasp.position_force_bound R > 0 (a search config derives it, "
                         "rexfs.jobs.force_bound.derive_force_bound)", field="grasp.position_tolerance")
    if len(margins.normal_spread_deg) not in (0, problem.candidates.n):
        raise InputError(f"needs one spread per candidate ({problem.candidates.n}), got "
                         f"{len(margins.normal_spread_deg)}", field="grasp.position_normal_spread_deg")
    c, W = problem.candidates, problem.wrench_set
    if contact.kind != "frictionless":
        c = c.with_mu(margins.effective_mu(c.mu))
    if contact.torsion and margins.friction > 0:
        contact = replace(contact, torsional_mu=contact.torsional_mu * (1 - margins.friction))
    if margins.load > 0:
        W = W.scaled(1 + margins.load)
    if margins.position_tolerance > 0:
        W = with_moment_box(W, problem.fingers * margins.position_tolerance * margins.force_bound)
    return replace(problem, candidates=c, wrench_set=W, contact=contact)


def with_moment_box(W: WrenchSet, half_width: float) -> WrenchSet:
    """``W + {(0, e): |e|_inf <= half_width}``: every vertex plus every corner of the moment box (module
    docstring), vertex-major."""
    d = W.dim
    k = W.D - d
    corners = np.array(np.meshgrid(*[[1.0, -1.0]] * k, indexing="ij")).reshape(k, -1).T * half_width
    E = np.hstack([np.zeros((len(corners), d)), corners])
    V = (W.vertices[:, None, :] + E[None, :, :]).reshape(-1, W.D)
    return WrenchSet(V, W.origin, f"{W.description} + moment box {half_width:.6g}")


def force_bound(problem, margins: Margins, rho_of) -> float:
    """The force bound R of the position tolerance (module docstring): ``rho_of(robust problem)`` is the
    certified rho of a search (None: infeasible). InputError naming ``grasp.position_tolerance`` when
    no R is found in :data:`MAX_STEPS` steps or the problem has no solution."""
    R, rho, last = 0.0, None, None
    for _ in range(MAX_STEPS):
        rho = rho_of(robust(problem, replace(margins, position_tolerance=margins.position_tolerance if R else 0.0,
                                             force_bound=R)))
        if rho is None:
            raise InputError("no grasp of the candidates holds under this tolerance (the robust problem is "
                             "infeasible)", field="grasp.position_tolerance")
        if R and rho * (1 + BOUND_TOL) <= R:
            return R
        target = rho
        if last is not None and R > last[0]:  # the secant's fixed point, where it lies beyond: fewer searches
            slope = (rho - last[1]) / (R - last[0])
            if 0 <= slope < 1:
                target = max(rho, (rho - slope * R) / (1 - slope))
        last, R = (R, rho), (1 + SLACK) * target
    raise InputError(f"no force bound R >= rho(R) found in {MAX_STEPS} steps (last rho {rho:.6g}): the moment "
                     "error m d rho grows as fast as the forces it needs; reduce the tolerance",
                     field="grasp.position_tolerance")


def normal_spread_deg(points, normals, distance: float, *, segments=None, triangles=None, face_normals=None):
    """Per candidate (n,): the largest angle (degrees) between its outward normal and the outward normal
    of a surface piece within ``distance`` of its point (module docstring): the edges ``segments`` (k, 2,
    2) of a 2D outline, or the ``triangles`` (k, 3, 3) of a 3D mesh with their ``face_normals`` (k, 3).
    Distances are exact (point to segment, point to triangle). InputError where a point lies farther
    than ``ON_SURFACE`` (relative to the surface's size) from the surface: its landings are not known."""
    from scipy.spatial import cKDTree

    P, N = np.asarray(points, float), np.asarray(normals, float)
    if segments is not None:
        a, b = segments[:, 0], segments[:, 1]
        t = b - a
        fn = np.column_stack([t[:, 1], -t[:, 0]])  # outward for a counter-clockwise outline
        pieces, centre = segments, 0.5 * (a + b)
    else:
        pieces, fn, centre = triangles, np.asarray(face_normals, float), triangles.mean(axis=1)
    fn = fn / np.linalg.norm(fn, axis=1, keepdims=True)
    reach = np.linalg.norm(pieces - centre[:, None, :], axis=2).max()  # every piece within reach of its centre
    near = cKDTree(centre).query_ball_point(P, distance + reach)
    size = float(np.ptp(pieces.reshape(-1, pieces.shape[2]), axis=0).max())
    spread = np.zeros(len(P))
    for i, js in enumerate(near):
        js = np.asarray(js, int)
        gap = _distance(P[i], pieces[js])
        if not len(js) or gap.min() > ON_SURFACE * size:
            raise InputError(f"candidate {i} lies {gap.min() if len(js) else np.inf:.3g} from the object's surface: "
                             "where it lands is unknown", field="grasp.position_tolerance")
        cos = np.clip(fn[js[gap <= distance]] @ (N[i] / np.linalg.norm(N[i])), -1.0, 1.0)
        spread[i] = math.degrees(float(np.arccos(cos.min())))
    return spread


def _distance(p, pieces) -> np.ndarray:
    """Distance from the point ``p`` to each segment (k, 2, d) or triangle (k, 3, 3)."""
    if pieces.shape[1] == 2:
        a, t = pieces[:, 0], pieces[:, 1] - pieces[:, 0]
        s = np.clip(((p - a) * t).sum(1) / np.maximum((t * t).sum(1), 1e-300), 0.0, 1.0)
        return np.linalg.norm(a + s[:, None] * t - p, axis=1)
    import trimesh

    return np.linalg.norm(trimesh.triangles.closest_point(pieces, np.tile(p, (len(pieces), 1))) - p, axis=1)
