"""Contact forces for a grasp controller: at every control tick, the forces the
fingers must apply to balance the wrench the controller measures.

The quadratic program, for m chosen contacts of one grasp::

    min  sum_i weight_i |f_i|^2                                   (N^2; weight_i = 1 by default)
    s.t. sum_i W_i c_i = -w                                       (REFS eq. 2)
         c_i in cone(V_i) = {V_i u : u >= 0}                      (the linearized friction cone)

``c_i`` are contact i's local variables (:mod:`rexfs.problem.contacts`: the force in the frame
``[n_in, t1, t2]`` of :func:`rexfs.problem.grasp_map.local_frames`, then the soft finger's torsion),
``W_i`` its grasp-map block (``GraspMap.blocks``, eq. 2), ``f_i`` its force on the object in the
object frame (``|f_i| = |c_i[:kf]|``), and ``V_i`` the unit edges of the contact model's
*inscribed* polyhedral cone (``ContactModel.generators(mu_i, d, "inscribed")``, eq. 10) with
``edges`` sides (default: the model's ``edges``, the config's ``grasp.cone_edges``). The balance
``sum_i G_i f_i = -w`` is Subproblem 2's (eq. 8): the contacts hold the object against the external
wrench ``w = (f, m)`` with moments about the grasp's moment origin (W_R's ``origin``). The cone is
written by its facets (:func:`cone_facets`, from the same edges), on which osqp converges far
faster than on the edge weights ``u`` (whose objective is only semidefinite).

Linearized, conservative: the inscribed cone lies inside the exact cone (eq. 3), so the forces
returned are always feasible for the exact Subproblem 2, and a wrench reported ``infeasible``
may still be balanced by the exact cone only within the L-gon's margin: its inradius is
``mu cos(pi / L)``. As L grows the value converges to the exact minimum-norm SOCP (Subproblem 2
with ``criterion = "total"``, section IV-A, squared) with error O(1 / L^2) (tests/control/).
The objective is the forces' norm only, as in that criterion: a soft finger's torsions are not
penalized (unique whenever the contacts' normals are linearly independent). A soft finger's
inscribed cone is the model's (the L-gon and the torsion interval both shrunk by 1 / sqrt(2)):
conservative, but it does not tend to the exact cone as L grows.

Statuses (:mod:`rexfs.status`): ``optimal`` (the backend solved it and the forces balance ``w`` to
:data:`BALANCE_TOL` of its own scale), ``infeasible`` (HiGHS proves that no force in the
linearized cones balances ``w``: an answer, not an exception), ``numerical_failure`` (anything
else). Bad input (a wrench that is not D finite numbers of magnitude <= 1e15, :func:`check_wrench`; an
unknown solver; a tampered run folder) raises :class:`rexfs.errors.InputError` naming the field.

Units: the caller's (SI by convention). The QP runs in the unit scaling of
:mod:`rexfs.problem.scaling`: lengths over the contacts' largest distance from the moment origin,
the wrench over its own largest component (the minimizer is positively homogeneous in ``w``), so
solver tolerances are relative whatever the units.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..problem.candidates import Candidates
from ..problem.contacts import ContactModel
from ..problem.grasp_map import GraspMap
from ..problem.grasp_problem import GraspProblem
from ..problem.run_folder import ECHOED, RunFolder, to_object_frame
from ..solvers import DEFAULT_QP, LPProblem, QPProblem, check_qp_solver, qp_template, solve_lp, solve_qp
from ..status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL
from ..validate import MAX_ABS

BALANCE_TOL = 1e-6  # largest balance residual of optimal forces, relative to the wrench's largest component
# a tick's osqp: a loose tolerance, then polishing; at most 1000 iterations (~0.5 ms) per attempt
CONTROLLER_OSQP = {"eps_abs": 1e-4, "eps_rel": 1e-4, "max_iter": 1000}
FALLBACK_QP = "clarabel"


@dataclass(frozen=True, eq=False)
class Grasp:
    """The ``contacts`` (candidate indices) of one :class:`~rexfs.problem.grasp_map.GraspMap`: the
    grasp whose forces are wanted; for a robot grasp folder, its ``postures`` (pregrasp, grasp and
    squeeze joint angles of a position-controlled hand, :mod:`rexfs.robots.squeeze`; None otherwise)."""

    data: GraspMap
    contacts: tuple
    postures: dict | None = None

    @classmethod
    def from_arrays(cls, points, normals, mu, contact="point", origin=None) -> "Grasp":
        """Every row a contact: ``points`` (m, d), outward ``normals`` (m, d), friction ``mu`` (a number
        or (m,)), the contact model (a ``grasp.contact`` name or a :class:`ContactModel`) and the
        moment origin (default: the object frame's)."""
        cands = Candidates(points, normals, mu, source="grasp", orientation="outward")
        model = ContactModel(contact) if isinstance(contact, str) else contact
        model.check_dim(cands.dim, cands.mu)
        origin = np.zeros(cands.dim) if origin is None else np.asarray(origin, float)
        return cls(GraspMap(cands, model, origin), tuple(range(cands.n)))


def _contact_indices(contacts, n: int, field: str = "contacts", source: str | None = None) -> tuple:
    if contacts is None or isinstance(contacts, (str, bytes)) or not hasattr(contacts, "__len__"):
        raise InputError(f"must be a sequence of candidate indices, got {contacts!r}", source=source, field=field)
    items = list(contacts)
    if (not items or any(isinstance(c, bool) or not isinstance(c, numbers.Integral) or not 0 <= c < n for c in items)
            or len(set(items)) != len(items)):
        raise InputError(f"must be distinct integer candidate indices in [0, {n}), got {items!r}",
                         source=source, field=field)
    return tuple(int(c) for c in items)


def grasp_of(source, contacts=None) -> Grasp:
    """The :class:`Grasp` of ``source``: a :class:`Grasp`; a search result (what :func:`rexfs.solve`
    returns, or a search job's result); a grasp job's result (:func:`grasp_job`); a run folder of
    either job or its ``result.json`` (:func:`load_run`); a :class:`GraspProblem` or :class:`GraspMap`
    with ``contacts`` (candidate indices)."""
    from ..jobs.search import SearchRun
    from ..result import JobRecord
    from ..search.result import SearchResult

    if contacts is not None and not isinstance(source, (GraspProblem, GraspMap)):
        raise InputError(f"given with a {type(source).__name__}, which names its own contacts: contacts go with a "
                         "GraspProblem or GraspMap only", field="contacts")
    if isinstance(source, Grasp):
        return source
    if isinstance(source, (str, Path)):
        return load_run(source)
    if isinstance(source, JobRecord) and source.job == "grasp":
        return grasp_job(source.to_dict(), f"the grasp result {source.name!r}")
    if isinstance(source, SearchRun):
        source = source.search
    if isinstance(source, SearchResult):
        if source.problem is None or not source.contacts:
            raise InputError(f"a {source.status} search result without a grasp (no contacts or no problem)",
                             field="result")
        return Grasp(source.problem.data, _contact_indices(source.contacts, source.problem.candidates.n))
    if isinstance(source, GraspProblem):
        source = source.data
    if isinstance(source, GraspMap):
        return Grasp(source, _contact_indices(contacts, source.candidates.n))
    raise TypeError(f"forces: expected a search or grasp result, a run folder, a GraspProblem, a GraspMap or a "
                    f"Grasp, got {type(source).__name__}")


def _stored(value, shape: tuple, where: str, field: str) -> np.ndarray:
    """``value`` of result.json as a finite float array of ``shape``; else an InputError naming ``field``."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != shape or not np.isfinite(a).all():
        raise InputError(f"must be {shape} finite numbers", source=where, field=field)
    return a


def load_run(path) -> Grasp:
    """The grasp of a search or grasp run folder (or its ``result.json``; a grasp run: :func:`grasp_job`),
    read by :class:`rexfs.problem.run_folder.RunFolder`. A search run's problem is rebuilt from the
    folder's resolved ``config.toml`` + ``candidates.csv`` (as ``rexfs verify`` does; the robust problem
    when the run had margins) and must have the digest ``result.json`` names; the contacts come from
    ``result.json``, whose contact points, normals and mu must equal the rebuilt ones: an edited
    friction coefficient is refused, never used."""
    folder = RunFolder(path)
    doc = folder.result
    if doc.get("job") == "grasp":
        return _robot_grasp(folder)
    if doc.get("job", "search") != "search":
        raise InputError("not a search or grasp result: rexfs.forces reads the grasp of a search or grasp run",
                         source=folder.where, field="job")
    problem = folder.search_config().problem
    idx = _contact_indices(doc.get("contacts"), problem.candidates.n, source=folder.where)
    folder.require_contacts_match(problem, idx)
    return Grasp(problem.data, idx)


def grasp_job(doc: dict, where: str = "result.json") -> Grasp:
    """The grasp a ``job = "grasp"`` run chose (:mod:`rexfs.robots.pipeline`; ``doc``: its
    ``result.json``), in the object frame, moments about W_R's origin, as W_R itself. The problem is
    rebuilt from the config echoed in ``doc`` and placed as the run placed it
    (:meth:`rexfs.problem.run_folder.RunFolder.placement`: the robust problem under margins, the
    candidates ``pipeline.candidate_labels`` keeps, W_R in the object frame; relative paths against the
    config's folder as recorded), and the recorded object pose must be that placement. The chosen
    contacts' mu come from that problem; their points and normals are ``chosen``'s (world frame),
    which must equal the rebuilt candidates' placed by the pose -- unless the pipeline polished them:
    then they are the polished points the fingers touch, taken back to the object frame by the pose."""
    return _robot_grasp(RunFolder(result=doc, where=where))


def _robot_grasp(folder: RunFolder) -> Grasp:
    chosen = folder.chosen()
    folder.echo()  # a result without its config echo is refused before anything is rebuilt
    placed = folder.placement()
    R, pos, problem, where = placed.rotation, placed.position, placed.problem, folder.where
    c = problem.candidates
    idx = list(_contact_indices(chosen.get("contacts"), c.n, "chosen.contacts", where))
    postures = chosen.get("postures") if isinstance(chosen.get("postures"), dict) else None
    if chosen.get("polished") is None:
        folder.require_match("chosen.contact_points", c.points[idx] @ R.T + pos, ECHOED)
        folder.require_match("chosen.contact_normals", c.normals[idx] @ R.T, ECHOED)
        return Grasp(problem.data, tuple(idx), postures)
    points = _stored(chosen.get("contact_points"), (len(idx), 3), where, "chosen.contact_points")
    normals = _stored(chosen.get("contact_normals"), (len(idx), 3), where, "chosen.contact_normals")
    points, normals = to_object_frame(R, pos, points, normals)
    moved = Grasp.from_arrays(points, normals, c.mu[idx], problem.contact, problem.wrench_set.origin)
    return replace(moved, postures=postures)


@dataclass
class ForceSolution:
    """The forces of one wrench: ``status`` (module docstring), ``forces`` (m, d) that the fingers
    apply to the object in the object frame (N; None unless optimal), ``torsions`` (m,) about the
    inward normals (N m; soft fingers only), ``value`` = sum_i weight_i |f_i|^2 (N^2), ``residual``
    (the balance's, relative to the wrench's largest component), the ``solver``, its ``raw_status``
    and ``iterations`` (osqp); from :func:`forces` on a robot grasp folder, its ``postures``
    (:attr:`Grasp.postures`)."""

    status: str
    forces: np.ndarray | None
    torsions: np.ndarray | None
    value: float
    residual: float
    solver: str
    raw_status: str = ""
    iterations: int = -1
    postures: dict | None = None  # a robot grasp folder's (Grasp.postures), from forces()

    def __repr__(self) -> str:
        top = "None" if self.forces is None else f"{np.linalg.norm(self.forces, axis=1).max():.4g} N"
        return f"ForceSolution(status={self.status!r}, max_force={top}, solver={self.solver!r})"


def cone_facets(V: np.ndarray) -> np.ndarray:
    """The facets ``F`` (rows, k) of the polyhedral cone spanned by the unit edges ``V`` (k, L'):
    ``c`` is in the cone iff ``F c <= 0``. Qhull's hull of the origin and the edges; its facets
    through the origin are the cone's (the others close the hull)."""
    from scipy.spatial import ConvexHull, QhullError  # here: scipy.spatial is a heavy import

    k = V.shape[0]
    if k == 1:  # a ray (frictionless): c >= 0
        return -np.ones((1, 1))
    try:
        E = ConvexHull(np.vstack([np.zeros(k), V.T])).equations  # normal . x + offset <= 0 inside
    except QhullError:
        raise InputError("a friction cone with an empty interior (mu = 0 at a contact?): use the frictionless "
                         "contact model", field="mu") from None
    N = E[np.abs(E[:, -1]) < 1e-9, :-1]
    _, keep = np.unique(np.round(N, 9), axis=0, return_index=True)  # a facet split into simplices, once
    return N[np.sort(keep)]


class ForceQP:
    """The QP of the module docstring for one grasp, built once in unit scaling (the constant part,
    pinocchio's Model): variables ``x = (c_1..c_m)``, ``P``, the balance ``A x = b`` and the
    linearized cones ``G x <= 0`` (``G`` block-diagonal, each block the :func:`cone_facets` of the
    contact's inscribed edges ``V_i``: the same cone as ``c_i = V_i u_i, u_i >= 0``, but a strictly
    convex objective in the forces, which osqp's ADMM needs to converge fast)."""

    def __init__(self, grasp: Grasp, *, edges: int | None = None, weights=None):
        data, idx = grasp.data, list(grasp.contacts)
        cands, origin = data.candidates, np.asarray(data.origin, float)
        r = cands.points[idx] - origin
        self.length = float(np.linalg.norm(r, axis=1).max()) or 1.0
        model = data.model if edges is None else replace(data.model, edges=edges)
        self.edges = model.edges
        scaled = GraspMap(Candidates(r / self.length, cands.normals[idx], cands.mu[idx], orientation="outward"), model.scaled(self.length),
                          np.zeros(data.dim))
        m, d, D, k, kf = len(idx), data.dim, data.D, data.k, data.kf
        self.m, self.d, self.D, self.k, self.kf = m, d, D, k, kf
        self.weights = _weights(weights, m)
        self.A = np.hstack(list(scaled.blocks))  # (D, m k): sum_i W_i c_i
        self.G = sp.block_diag([cone_facets(scaled.model.generators(mu, d, "inscribed"))
                                for mu in scaled.candidates.mu], format="csc")
        self.n = m * k
        p = np.zeros((m, k))
        p[:, :kf] = self.weights[:, None]
        self.P = sp.diags(p.ravel(), format="csc")  # 1/2 x'Px = 1/2 sum_i weight_i |f_i|^2
        self._force_map = scaled.force_map  # (m, d, kf)
        self._factors = np.concatenate([np.ones(d), np.full(D - d, 1.0 / self.length)])

    def rhs(self, wrench) -> tuple[np.ndarray, float]:
        """(b, s): the balance's right-hand side in unit scaling and the wrench's scale s (:func:`check_wrench`)."""
        w = check_wrench(wrench, self.D) * self._factors
        s = float(np.abs(w).max())
        return -w / (s or 1.0), s

    def solution(self, x, status: str, b, s: float, solver: str, raw: str = "", iterations: int = -1) -> ForceSolution:
        """The forces of the solver's ``x``, or, when it found none, the status :meth:`undecided` proves."""
        if status != OPTIMAL:
            return ForceSolution(self.undecided(b), None, None, np.nan, np.nan, solver, raw, iterations)
        c = x.reshape(self.m, self.k)
        residual = float(np.abs(self.A @ x - b).max())
        if residual > BALANCE_TOL or (self.G @ x).max() > BALANCE_TOL:
            return ForceSolution(NUMERICAL_FAILURE, None, None, np.nan, residual, solver, raw, iterations)
        f = np.einsum("mdk,mk->md", self._force_map, c[:, : self.kf]) * s
        tau = c[:, self.kf] * s * self.length if self.k > self.kf else None
        value = float(self.weights @ (f * f).sum(1))
        return ForceSolution(OPTIMAL, f, tau, value, residual, solver, raw, iterations)

    def undecided(self, b) -> str:
        """``infeasible`` when HiGHS proves ``{c : A c = b, G c <= 0}`` empty, else ``numerical_failure``."""
        lp = solve_lp(LPProblem(np.zeros(self.n), self.G.toarray(), np.zeros(self.G.shape[0]), self.A, b, (None, None)))
        return INFEASIBLE if lp.status == INFEASIBLE else NUMERICAL_FAILURE

    def zero(self, solver: str) -> ForceSolution:
        """w = 0: no force at all, exactly."""
        return ForceSolution(OPTIMAL, np.zeros((self.m, self.d)), np.zeros(self.m) if self.k > self.kf else None,
                             0.0, 0.0, solver)


def check_wrench(wrench, D: int) -> np.ndarray:
    """``wrench`` as D floats: the force, then the moment about the grasp's origin (D = 3 in 2D, 6 in 3D),
    each finite and of magnitude <= :data:`rexfs.validate.MAX_ABS` (beyond, the squared forces overflow);
    any other value -- text, a wrong length, NaN, 1e300 -- an InputError naming ``wrench``."""
    need = f"must be {D} finite numbers of magnitude <= {MAX_ABS:g} (force, then moment about the grasp's origin)"
    try:
        w = np.asarray(wrench)
    except (TypeError, ValueError):  # ragged nested sequences
        w = None
    if w is None or w.dtype.kind not in "iuf" or w.shape != (D,):
        shown = repr(wrench) if len(repr(wrench)) <= 80 else repr(wrench)[:77] + "..."
        raise InputError(f"{need}, got {type(wrench).__name__} {shown}", field="wrench")
    w = w.astype(float)
    bad = np.flatnonzero(~np.isfinite(w) | (np.abs(w) > MAX_ABS))
    if bad.size:
        raise InputError(f"{need}: component {int(bad[0])} is {float(w[bad[0]])!r}", field="wrench")
    return w


def _weights(weights, m: int) -> np.ndarray:
    if weights is None:
        return np.ones(m)
    try:
        w = np.asarray(weights)
    except (TypeError, ValueError):  # ragged nested sequences
        w = np.zeros(0)
    w = w.astype(float) if w.dtype.kind in "iuf" else np.zeros(0)
    if w.shape != (m,) or not np.isfinite(w).all() or (w <= 0).any() or (w > MAX_ABS).any():
        raise InputError(f"must be {m} positive numbers (one per contact), got {np.asarray(weights).tolist()!r}",
                         field="weights")
    return w


def forces(grasp, wrench, contacts=None, *, edges: int | None = None, weights=None, solver: str = DEFAULT_QP,
           settings: dict | None = None) -> ForceSolution:
    """The minimum-norm contact forces that balance ``wrench`` (module docstring), in one qpsolvers
    call with the backend ``solver`` (any installed one: :func:`rexfs.solvers.qp_solvers`; osqp
    by default). ``grasp``: anything :func:`grasp_of` takes (``contacts`` with a problem or grasp
    map); ``edges``: the sides L of the linearized cones; ``weights``: one per contact;
    ``settings``: the backend's own options. A controller re-solving every tick uses
    :class:`ForceController` (built once, warm-started)."""
    check_qp_solver(solver)
    if settings is not None and not isinstance(settings, Mapping):
        raise InputError(f"must be a mapping of the backend's options, got {type(settings).__name__}", field="settings")
    g = grasp_of(grasp, contacts)
    qp = ForceQP(g, edges=edges, weights=weights)
    b, s = qp.rhs(wrench)
    sol = qp.zero(solver) if s == 0 else _solve_once(qp, b, s, solver, settings)
    sol.postures = g.postures
    return sol


def _solve_once(qp: ForceQP, b, s: float, solver: str, settings: dict | None = None) -> ForceSolution:
    sol = solve_qp(QPProblem(qp.P, qp.A, b, qp.G), solver=solver, settings=settings)
    return qp.solution(sol.x, sol.status, b, s, solver, sol.raw_status)


class ForceController:
    """:func:`forces` for a controller: the QP built and osqp set up (its KKT matrix factored) once
    for the grasp; each :meth:`solve` changes only the wrench (``l = u = b`` of the balance rows)
    and warm-starts from the previous tick's solution. osqp directly, not through qpsolvers:
    ``qpsolvers.solve_problem`` sets up a fresh osqp solver on every call
    (:mod:`rexfs.solvers.qp`), which is what a controller must not pay per tick.

    A tick runs osqp to a loose tolerance (:data:`CONTROLLER_OSQP`) and polishes: the polished
    solution (the KKT system of the active set) is exact when osqp found the active set, and it is
    kept when it passes :meth:`ForceQP.solution`'s checks. Else osqp goes on from where it stopped
    to its full tolerance (``rexfs.solvers.qp.OSQP_SETTINGS``), and if its ADMM stalls there too (a
    degenerate tick: as many active facets and balance rows as variables; ``results/forces.md``
    counts them) the tick is solved once by the ``fallback`` backend through qpsolvers (default
    clarabel, an interior-point method; None: report the status), whose name the solution
    carries. ``settings``: osqp's own, over :data:`CONTROLLER_OSQP`."""

    def __init__(self, grasp, contacts=None, *, edges: int | None = None, weights=None, settings: dict | None = None,
                 fallback: str | None = FALLBACK_QP):
        if fallback is not None:
            check_qp_solver(fallback, field="fallback")
        self.fallback = fallback
        g = grasp_of(grasp, contacts)
        self.postures = g.postures  # a robot grasp folder's pregrasp / grasp / squeeze (None otherwise)
        self.qp = ForceQP(g, edges=edges, weights=weights)
        self._template = qp_template(self.qp.P, self.qp.A, self.qp.G, settings={**CONTROLLER_OSQP, **(settings or {})})

    def solve(self, wrench) -> ForceSolution:
        """The forces for this tick's measured ``wrench`` (D,)."""
        b, s = self.qp.rhs(wrench)
        if s == 0:
            return self.qp.zero("osqp")
        iterations = 0
        for eps in (None, self._template.full_tolerance):
            sol = self._template.solve(b, eps=eps)
            iterations += sol.iterations
            if sol.status == OPTIMAL:
                out = self.qp.solution(sol.x, OPTIMAL, b, s, "osqp", sol.raw_status, iterations)
                if out.status == OPTIMAL:
                    return out
        if self.fallback is None:
            return self.qp.solution(None, NUMERICAL_FAILURE, b, s, "osqp", sol.raw_status, iterations)
        return _solve_once(self.qp, b, s, self.fallback)
