"""Force-closure synthesis as a BMI (sec. 3.1 of Dai-Majumdar-Tedrake), solved by sequential SDP.

Unknowns per contact ``i``: the point ``x_i`` (m, object frame, moments about the origin), the force
``f_i`` (N) and -- for the ellipsoid -- the unit outward normal ``c_i`` and a scale ``lam_i``; for a
polyhedron ``c_i`` and a plane offset ``d_i``; for linearized cones ``z_i``, ``R_i``, ``w_i`` (below).

Sign convention: ``c_i`` is the *outward* unit normal (as in the paper and the repo); the finger
pushes *into* the object, so ``f_i`` lies in the cone around ``-c_i``. The paper's (11a), written for
the force along the axis, becomes ``-c_i' f_i > |f_i| / sqrt(1 + mu^2)``.

Constraints (all degree <= 2):

* (8a) ``G G' >= eps I`` (lifted LMI, quadratic in ``x``); (8b) ``sum f_i = 0``, ``sum x_i x f_i = 0``;
* (10)-(11a) ``||f_i|| <= sqrt(1 + mu^2) (-c_i' f_i) - margin``: the strict interior via ``margin``;
* normalization ``sum_i -c_i' f_i = 1`` (total inward normal force 1 N), which excludes ``f = 0``;
* (8d) surfaces: sphere ``|x|^2 = r^2`` with ``c = x / r``; cylinder side ``x^2 + y^2 = r^2``,
  ``|z| <= h/2`` with ``c = (x, y, 0) / r``; ellipsoid ``sum x_k^2 / a_k^2 = 1`` with
  ``c = lam D x`` (``D = diag(a^-2)``), ``c' c = 1``, ``lam >= 0``;
* optional valid cuts (``force_balance_cuts``): ``(sum_i f_i)_k * f_jl = 0``, products of the linear
  force balance with the forces. They tighten the relaxation (a rank-one point satisfies them anyway)
  and make it prove that one contact cannot balance a nonzero force -- the plain relaxation does not.
  They are off by default: they couple all forces into one PSD block whose relaxation has no strict
  interior, and the SDP solver then stops at reduced accuracy (``inexact``) for m >= 3.
  Neither variant proves two contacts infeasible (G always has rank <= 5 then, but the relaxation is
  feasible): such instances end ``unknown``.

Linearized cones (``cone="linearized"``, eq. 12-14): per contact a unit quaternion ``z_i``
(``z_i' z_i = 1``) and its rotation matrix ``R_i`` as 9 further variables, ``R_i = R(z_i)`` (entries
homogeneous quadratics in ``z_i``). The template cone has the *outward* normal ``c_0 = (0, 0, -1)``
and unit edges ``e_0^j = (mu cos t_j, mu sin t_j, 1) / sqrt(1 + mu^2)`` around the *inward* axis
``-c_0 = (0, 0, 1)`` (``t_j = 2 pi j / n_edges``); so ``c_i = R_i c_0`` is the outward normal and the
edges ``e_i^j = R_i e_0^j`` point into the object. ``f_i = R_i E_0 w_i`` (bilinear in ``R_i, w_i``),
``w_i^j >= margin`` (strict interior), normalization ``sum_ij w_i^j = sqrt(1 + mu^2)`` (the same
``sum_i -c_i' f_i = 1``). ``R_i`` as variables (rather than the paper's ``e_i^j``) keeps every
constraint of degree 2 with ``9`` instead of ``3 n_edges`` extra variables.

Polyhedra (:class:`PolyhedronSurface`, eq. 15-17): per contact the outward unit normal ``c_i`` and offset
``d_i`` of a supporting plane, ``c_i' x_i + d_i = 0``, ``c_i' v + d_i <= 0`` for every vertex ``v``,
``A_s x_i <= b_s`` (the shrunk polyhedron ``P_s``) and ``c_i' c_i = 1``; the program picks the facets.

Only a point that passes an *independent* check is ``feasible``: points on the surface, the surface
normals recomputed from the points, every force strictly inside its friction cone, and the origin
strictly inside the hull of the linearized-cone wrenches (:func:`rexfs.closure.quality.q1_metric` > 0).
For polyhedra also: each point inside the shrunk facet of the facet it lies on, and the solver's
normal equal to that facet's outward normal (``NORMAL_TOL``); for linearized cones also: each force
strictly inside the solver's rotated cone (edges recomputed as ``R(z_i / |z_i|) e_0^j``; its
rotation about the normal is the solver's choice), the cone's axis equal to the recomputed normal,
and Q1 > 0 computed from those edges.

Linearized cones on polyhedra: the facet planes pinned by the vertex inequalities leave the lifted
feasible set without a strict interior, and most SDPs end at reduced accuracy (``inexact``). Those
iterates are used as proposals (``accept_inexact``, counted in ``inexact_sdp_calls``); the outcome
still rests on the direct and independent checks. Some seeds stall (``unknown``): the jobs reseed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..bmi import Program, solve_bmi
from ..bmi.sequential_sdp import FEASIBLE, UNKNOWN, BMIResult
from ..errors import InputError
from ..spatial import quat_rotation, skew
from .quality import edge_wrenches, hull_q1, q1_metric
from .shapes import (NORMAL_TOL, SURFACE_TOL, CylinderSurface, EllipsoidSurface, PolyhedronSurface,
                     SphereSurface)

__all__ = ["ClosureOptions", "ClosureResult", "synthesize_closure", "template_cone_edges", "C0"]

CONES = ("nonlinear", "linearized")
C0 = np.array([0.0, 0.0, -1.0])  # outward normal of the template cone (its edges point along -C0)


def template_cone_edges(mu: float, n_edges: int) -> np.ndarray:
    """``(3, n_edges)`` unit edges ``e_0^j`` around ``-C0 = (0, 0, 1)`` (module docstring)."""
    t = 2 * np.pi * np.arange(n_edges) / n_edges
    return np.vstack([mu * np.cos(t), mu * np.sin(t), np.ones(n_edges)]) / np.sqrt(1.0 + mu * mu)


def _grasp_gram(xs):
    """``G G'`` of eq. (9) as a 6x6 object matrix: ``[[m I, -sum [x]], [sum [x], sum |x|^2 I - x x']]``."""
    m = len(xs)
    M = np.empty((6, 6), dtype=object)
    S = [[sum(skew(x)[r, c] for x in xs) for c in range(3)] for r in range(3)]
    for r in range(3):
        for c in range(3):
            M[r, c] = 0.0 * xs[0][0] + (float(m) if r == c else 0.0)
            M[3 + r, c] = S[r][c]
            M[r, 3 + c] = S[c][r]  # (sum [x]x)'
            M[3 + r, 3 + c] = sum(((x @ x) if r == c else 0.0) - x[r] * x[c] for x in xs)
    return M


def build_closure_program(shape, m: int, mu: float, *, margin: float = 1e-2, eps: float = 1e-2,
                          force_balance_cuts: bool = False, cone: str = "nonlinear", n_edges: int = 8,
                          return_info: bool = False):
    """The BMI of sec. 3.1; returns ``(program, points, forces)`` (object arrays of expressions), and
    with ``return_info`` a fourth item: ``{"normals": [...], "quaternions": [...]}`` (expressions;
    ``quaternions`` only for ``cone="linearized"``)."""
    if cone not in CONES:
        raise InputError(f"cone must be one of {CONES}, got {cone!r}")
    prog = Program()
    xs = [prog.new_vars(3, f"x{i}") for i in range(m)]
    fs = [prog.new_vars(3, f"f{i}") for i in range(m)]
    k = float(np.sqrt(1.0 + mu * mu))
    normals, quats, weights = [], [], []
    if cone == "nonlinear":
        normal_force = []
        for x, f in zip(xs, fs):
            c = shape.add_contact(prog, x)
            fn = -(c @ f)  # inward normal force, N
            normal_force.append(fn)
            normals.append(c)
            prog.add_soc([k * fn - margin, *f])
        prog.add_eq(sum(normal_force) - 1.0)
    else:
        E0 = template_cone_edges(mu, n_edges)
        for i, (x, f) in enumerate(zip(xs, fs)):
            z = prog.new_vars(4, f"z{i}")
            prog.add_eq(z @ z - 1.0)  # (12a)
            R = prog.new_vars(9, f"R{i}").reshape(3, 3)
            prog.add_eq((R - quat_rotation(z)).ravel())
            c_lin = R @ C0  # (12b): the outward normal
            w = prog.new_vars(n_edges, f"w{i}")
            prog.add_ineq([wj - margin for wj in w])  # (14), strict via margin
            prog.add_eq(f - R @ (E0 @ w))  # (13)-(14): f = sum_j w_j R e_0^j
            if isinstance(shape, PolyhedronSurface):
                c = shape.add_contact(prog, x, c=c_lin)
            else:
                c = shape.add_contact(prog, x)
                prog.add_eq(c - c_lin)
            normals.append(c_lin)
            quats.append(z)
            weights.extend(w)
        prog.add_eq(sum(weights) - k)  # = sum_i -c_i' f_i = 1 at a rank-one point
    balance = sum(fs)
    prog.add_eq(balance)
    prog.add_eq(sum(skew(x) @ f for x, f in zip(xs, fs)))
    if force_balance_cuts:
        prog.add_eq([balance[a] * f[b] for a in range(3) for f in fs for b in range(3)])
    gram = _grasp_gram(xs)
    for r in range(6):
        gram[r, r] = gram[r, r] - eps
    prog.add_lmi(gram)
    if return_info:
        return prog, xs, fs, {"normals": normals, "quaternions": quats}
    return prog, xs, fs


@dataclass
class ClosureResult:
    """``status``: feasible (independent check passed) / infeasible (relaxation proof) / unknown /
    numerical_failure. Points in m, outward unit normals, forces in N (pushing into the object).
    For ``unknown`` / ``numerical_failure`` the points and forces are the last SDP iterate (not a
    grasp; ``contact_normals`` is None and ``check`` empty, unless the BMI converged and only the
    independent check failed); for ``infeasible`` they are None. ``cone`` is the cone model;
    ``cone_edges`` (``(m, n_edges, 3)``, unit, pointing into the object) the solver's rotated
    linearized cones ``R(z_i) e_0^j`` (``z_i`` normalized), None for nonlinear cones."""

    status: str
    contact_points: np.ndarray | None
    contact_normals: np.ndarray | None
    forces: np.ndarray | None
    mu: float
    sdp_calls: int
    time: float
    check: dict
    message: str
    bmi: BMIResult = field(repr=False, default=None)
    cone: str = "nonlinear"
    cone_edges: np.ndarray | None = None

    def to_dict(self) -> dict:
        """What ``result.json`` holds for a force-closure synthesis."""
        lst = lambda a: None if a is None else np.asarray(a, float).tolist()  # noqa: E731
        return {
            "status": self.status,
            "contact_points": lst(self.contact_points),
            "contact_normals": lst(self.contact_normals),
            "mu": float(self.mu),
            "forces": lst(self.forces),
            "sdp_calls": int(self.sdp_calls),
            "inexact_sdp_calls": int(self.bmi.inexact_sdp_calls) if self.bmi is not None else 0,
            "time": float(self.time),
            "check": dict(self.check),
            "message": self.message,
            "cone": self.cone,
            "cone_edges": lst(self.cone_edges),
        }


def independent_check(shape, points, forces, mu: float, n_edges: int = 8, *, solver_normals=None,
                      cone_edges=None) -> dict:
    """Check a grasp without the solver's variables: surface, cones, and linearized force closure.

    ``solver_normals``: the solver's ``c_i`` (polyhedra: must equal the facet normals).
    ``cone_edges``: the solver's linearized cones ``(m, n_e, 3)``; then each force must be strictly
    inside its cone, each cone's axis must be the recomputed normal, and Q1 is computed from these
    edges (``q1_linearized``) instead of ``n_edges``-edge cones of :func:`rexfs.closure.quality.q1_metric`."""
    if np.any(np.linalg.norm(points, axis=1) < 1e-12):  # no surface normal at the centre
        return {"surface_residual": float(shape.residual(points).max()), "passed": False}
    normals = shape.normals(points)
    fn = -np.einsum("ij,ij->i", normals, forces)
    cone_slack = fn - np.linalg.norm(forces, axis=1) / np.sqrt(1.0 + mu * mu)  # > 0: strictly inside
    residual = np.concatenate([forces.sum(axis=0), np.cross(points, forces).sum(axis=0)])
    G = np.vstack([np.hstack([np.eye(3)] * len(points)),
                   np.hstack([skew(p) for p in points])])
    check = {
        "surface_residual": float(shape.residual(points).max()),
        "cone_min_slack": float(cone_slack.min()),
        "equilibrium_residual": float(np.abs(residual).max()),
        "min_eig_GGt": float(np.linalg.eigvalsh(G @ G.T)[0]),
    }
    ok = True
    if cone_edges is None:
        q1 = q1_metric(points, normals, mu, n_edges)
        check.update(q1_linearized=q1.q1, n_edges=int(n_edges), origin_inside=q1.origin_inside)
    else:
        E = np.asarray(cone_edges, float)
        nxt = np.roll(E, -1, axis=1)
        facet = np.cross(E, nxt)  # inward facet normals of each cone (edges in counterclockwise order)
        facet /= np.linalg.norm(facet, axis=2, keepdims=True)
        lin_slack = np.einsum("ijk,ik->ij", facet, forces).min()
        axis = E.sum(axis=1)
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        q1 = hull_q1(edge_wrenches(points, E)).q1
        check.update(q1_linearized=q1, n_edges=int(E.shape[1]), origin_inside=q1 > 0,
                     linearized_cone_min_slack=float(lin_slack),
                     cone_axis_error=float(np.abs(axis + normals).max()))
        ok = lin_slack > 0 and check["cone_axis_error"] < NORMAL_TOL
    extra = getattr(shape, "extra_check", None)
    if extra is not None:
        ex = extra(points, solver_normals)
        check["shape"] = ex
        ok = ok and ex["passed"]
    check["passed"] = bool(ok and check["surface_residual"] < SURFACE_TOL and check["cone_min_slack"] > 0
                           and check["origin_inside"] and check["q1_linearized"] > 0)
    return check


@dataclass(frozen=True)
class ClosureOptions:
    """How :func:`synthesize_closure` searches: the program's ``margin`` and ``eps``
    (:func:`build_closure_program`), ``force_balance_cuts`` and ``cone`` ("nonlinear", eq. 10-11a, or
    "linearized", eq. 12-14, ``n_edges`` edges; with nonlinear cones ``n_edges`` is only the check's Q1
    cone); the sequential SDP's ``max_iter``, ``seed``, ``tol`` (also its feasibility tolerance),
    ``solver_settings``, ``accept_inexact`` and ``randomize`` (:func:`rexfs.bmi.solve_bmi`)."""

    margin: float = 1e-2
    eps: float = 1e-2
    n_edges: int = 8
    max_iter: int = 50
    seed: int = 0
    force_balance_cuts: bool = False
    tol: float = 1e-6
    cone: str = "nonlinear"
    solver_settings: dict | None = None
    accept_inexact: bool = True
    randomize: bool = True


def synthesize_closure(shape, m: int, mu: float, *, options: ClosureOptions | None = None,
                       **settings) -> ClosureResult:
    """Search ``m`` force-closure contacts on ``shape`` (a surface of :mod:`rexfs.closure.shapes`) with
    friction ``mu``; ``options`` (:class:`ClosureOptions`; its fields may also be given as keywords,
    ``cone="linearized"``, ``seed=...``). ``cone``: "nonlinear" (eq. 10-11a) or "linearized" (eq. 12-14,
    ``n_edges`` edges; then Q1 in the check uses these edges). With nonlinear cones ``n_edges`` is only the
    check's Q1 cone. ``accept_inexact``: use ``inexact`` SDP iterates as proposals (see
    :func:`rexfs.bmi.solve_bmi`); outcomes still need the direct and the independent checks.
    ``randomize``: Algorithm 1's randomization step (``False``: linearize at the last iterate; ``seed``
    then plays no role)."""
    opts = _checked(shape, m, mu, replace(options or ClosureOptions(), **settings))
    start = time.perf_counter()
    prog, xs, fs, info = build_closure_program(shape, int(m), float(mu), margin=opts.margin, eps=opts.eps,
                                               force_balance_cuts=opts.force_balance_cuts, cone=opts.cone,
                                               n_edges=opts.n_edges, return_info=True)
    bmi = solve_bmi(prog, max_iter=opts.max_iter, seed=opts.seed, tol=opts.tol, feas_tol=opts.tol,
                    solver_settings=opts.solver_settings, accept_inexact=opts.accept_inexact,
                    randomize=opts.randomize)
    elapsed = time.perf_counter() - start
    if bmi.x is None:
        return ClosureResult(bmi.status, None, None, None, float(mu), bmi.sdp_calls, elapsed, {}, bmi.message,
                             bmi, opts.cone)
    return _checked_result(shape, float(mu), opts, bmi, xs, fs, info, elapsed)


def _checked(shape, m, mu, opts: ClosureOptions) -> ClosureOptions:
    """``opts`` (``n_edges`` an int) after the checks of the input; InputError naming the bad one."""
    if not isinstance(shape, (SphereSurface, CylinderSurface, EllipsoidSurface, PolyhedronSurface)):
        raise InputError(f"unsupported shape {type(shape).__name__}")
    if int(m) != m or m < 1:
        raise InputError(f"m must be a positive integer, got {m!r}")
    if not (mu > 0 and np.isfinite(mu)):
        raise InputError(f"mu must be > 0, got {mu!r}")
    if opts.cone not in CONES:
        raise InputError(f"cone must be one of {CONES}, got {opts.cone!r}")
    if int(opts.n_edges) != opts.n_edges or opts.n_edges < 3:
        raise InputError(f"n_edges must be an integer >= 3, got {opts.n_edges!r}")
    return replace(opts, n_edges=int(opts.n_edges))


def _solver_cone_edges(mu: float, n_edges: int, quaternions) -> np.ndarray:
    """(m, n_edges, 3): the linearized cones' edges the solver chose, the template (:func:`template_cone_edges`)
    rotated by each contact's unit quaternion (NaN where the quaternion vanished)."""
    E0 = template_cone_edges(mu, n_edges)
    edges = []
    for q in quaternions:
        nq = np.linalg.norm(q)
        edges.append((quat_rotation(q / nq) @ E0).T if nq > 1e-12 else np.full((n_edges, 3), np.nan))
    return np.array(edges)


def _checked_result(shape, mu: float, opts: ClosureOptions, bmi: BMIResult, xs, fs, info,
                    elapsed: float) -> ClosureResult:
    """The result of the BMI's point ``bmi.x``: its contacts and forces, checked independently
    (:func:`independent_check`) when the BMI says feasible; a failed check makes it unknown."""
    val = lambda vs: np.array([[e.value(bmi.x) for e in v] for v in vs])  # noqa: E731
    points, forces = val(xs), val(fs)
    edges = _solver_cone_edges(mu, opts.n_edges, val(info["quaternions"])) if opts.cone == "linearized" else None
    solver_normals = val(info["normals"])
    check = {}
    if bmi.status == FEASIBLE:
        check = independent_check(shape, points, forces, mu, opts.n_edges, solver_normals=solver_normals,
                                  cone_edges=edges)
    status, message = bmi.status, bmi.message
    if status == FEASIBLE and not check["passed"]:
        status, message = UNKNOWN, "BMI converged but the independent check failed: " + message
    normals = shape.normals(points) if check else None
    return ClosureResult(status, points, normals, forces, mu, bmi.sdp_calls, elapsed, check, message, bmi,
                         opts.cone, edges)
