"""SOS lower bound of the Q1 metric and its maximization over contacts on a sphere (sec. 3.3 of
Dai-Majumdar-Tedrake, eq. 22-28, Algorithm 2).

The certificate itself (eq. 22-28: the wrench set, the S-procedure, the elimination of ``b``) and its
programs are :mod:`rexfs.closure.sos_certificate`; this module maximizes it over contacts on a sphere.

* :func:`sos_q1_bound` -- fixed ``V`` (fixed contacts and linearized cones): one SDP (step 1 of
  Algorithm 2), built directly as a sparse conic program. Any ``r`` it returns is a lower bound of the
  exact Q1 up to the solver's tolerance; :func:`rexfs.closure.quality.hull_q1` (qhull H-representation,
  Appendix) is the reference.
* :func:`optimize_sphere_grasp` -- Algorithm 2 on a sphere: alternate step 1 with step 2, a BMI in the
  contacts solved with :func:`rexfs.bmi.solve_bmi` (sequential SDP): ``L2_ij`` fixed, unknowns are the
  contact points ``x_i``, the tangent frames ``(u_i, v_i)`` that orient the linearized cones (edges
  ``e_ij = (-x_i / R + mu (cos t_j u_i + sin t_j v_i)) / sqrt(1 + mu^2)``, linear in them; the torques
  ``x_i x e_ij`` are bilinear), ``L1``, ``H`` and ``r`` (maximized). The sphere/frame constraints
  ``|x_i| = R``, ``|u_i| = |v_i| = 1``, ``u_i'v_i = u_i'x_i = v_i'x_i = 0`` are bilinear equalities. The
  BMI's point is then snapped exactly onto the sphere/orthonormal frames and re-certified by step 1,
  so every reported bound is an SOS certificate of the grasp actually reported.

* :func:`joint_step` -- ``L2`` and the contacts moved together by one SDP on the linearized BMI
  (trust region on rigid rotations of the contacts); our substitute for Algorithm 3, which searches
  them jointly by bisection on ``r`` over full BMIs (products of 28 Gram entries with bilinear wrenches:
  134 x 134 PSD blocks per contact after lifting). Alternation stalls short of the even grasp; the joint
  steps reach it (``scripts/q1_sphere.py`` runs both).

Not implemented: Algorithm 3's bisection itself, the force-closure constraints of sec. 3.1 inside step 2
(not needed: ``r > 0`` implies closure), other shapes than the sphere, and quaternion-rotated cones
(eq. 12-14; the free tangent frame plays that role).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..bmi import solve_bmi
from ..errors import InputError
from ..spatial import rotvec_matrix, tangent_frame
from ..status import FEASIBLE, TIMEOUT
from .quality import edge_wrenches, hull_q1
from .sos_certificate import SOSBound, build_contact_bmi, joint_step, sos_q1_bound

__all__ = ["SOSBound", "sos_q1_bound", "joint_step", "cone_edges_from_frames", "sphere_wrenches",
           "SphereGraspIteration", "SphereGraspOptions", "SphereGraspResult", "optimize_sphere_grasp",
           "grasp_plane_angles", "build_contact_bmi"]


# -------------------------------------------------------------------------- cones and wrenches on a sphere
def cone_edges_from_frames(normals, U, W, mu: float, n_edges: int) -> np.ndarray:
    """``(m, n_edges, 3)`` unit edges ``(-c_i + mu (cos t_j u_i + sin t_j w_i)) / sqrt(1 + mu^2)``,
    ``t_j = 2 pi j / n_edges``, for outward normals ``c_i`` and tangent frames ``(u_i, w_i)``."""
    th = 2 * np.pi * np.arange(n_edges) / n_edges
    C, U, W = (np.asarray(a, float) for a in (normals, U, W))
    e = -C[:, None, :] + mu * (np.cos(th)[None, :, None] * U[:, None, :] + np.sin(th)[None, :, None] * W[:, None, :])
    return e / np.sqrt(1.0 + mu * mu)


def sphere_wrenches(points, U, W, mu: float, n_edges: int, radius: float = 1.0) -> np.ndarray:
    """``(m * n_edges, 6)`` rows ``V_ij = (e_ij, x_i x e_ij)`` of eq. (22) for contacts on a sphere."""
    P = np.asarray(points, float)
    return edge_wrenches(P, cone_edges_from_frames(P / radius, U, W, mu, n_edges))


def _snap(points, U, W, radius):
    """Nearest exact configuration: points on the sphere, ``(u, w)`` an orthonormal tangent frame."""
    P = np.asarray(points, float)
    C = P / np.linalg.norm(P, axis=1, keepdims=True)
    Us, Ws = [], []
    for c, u, w in zip(C, np.asarray(U, float), np.asarray(W, float)):
        u = u - (u @ c) * c
        if np.linalg.norm(u) < 1e-6:
            u, _ = tangent_frame(c)
        u /= np.linalg.norm(u)
        w2 = np.cross(c, u)
        Us.append(u)
        Ws.append(w2 if w2 @ w >= 0 else -w2)
    return radius * C, np.array(Us), np.array(Ws)


def grasp_plane_angles(points) -> np.ndarray:
    """Pairwise angles (deg) between the contact directions projected on their best-fit plane through
    the centre (normal: the least singular vector of the points)."""
    P = np.asarray(points, float)
    n = np.linalg.svd(P)[2][-1]
    Pp = P - np.outer(P @ n, n)
    Pp /= np.linalg.norm(Pp, axis=1, keepdims=True)
    m = len(P)
    return np.array([np.degrees(np.arccos(np.clip(Pp[i] @ Pp[j], -1, 1)))
                     for i in range(m) for j in range(i + 1, m)])


# ------------------------------------------------------------------------------- Algorithm 2 on a sphere
@dataclass
class SphereGraspIteration:
    """One accepted grasp: ``sos_bound`` (step-1 certificate of this exact grasp), ``exact_q1``; the
    ``move`` that produced it (``"start"``, ``"alternation"`` or ``"joint"``), ``bmi_status`` (the
    step-2 BMI's outcome, or the joint step's SDP status) and ``sdp_calls`` spent on the move."""

    iteration: int
    sos_bound: float
    exact_q1: float
    points: np.ndarray
    angles: np.ndarray
    move: str
    bmi_status: str | None
    sdp_calls: int
    time: float

    def to_dict(self) -> dict:
        return {"iteration": self.iteration, "sos_bound": self.sos_bound, "exact_q1": self.exact_q1,
                "points": self.points.tolist(), "angles_deg": self.angles.tolist(), "move": self.move,
                "bmi_status": self.bmi_status, "sdp_calls": self.sdp_calls, "time": self.time}


@dataclass
class SphereGraspResult:
    """``status``: feasible (the grasp reported is force closure, its SOS bound certified) or timeout
    (``time_limit`` passed; the grasp reported is the last certified one); ``history``: one
    :class:`SphereGraspIteration` per accepted move (the start first)."""

    status: str
    points: np.ndarray
    frames: tuple
    history: list
    sdp_calls: int
    time: float
    message: str
    rejected: int = 0
    extras: dict = field(default_factory=dict)

    @property
    def sos_bound(self) -> float:
        return self.history[-1].sos_bound

    @property
    def exact_q1(self) -> float:
        return self.history[-1].exact_q1


def _values(x, vars3):
    return np.array([[x[next(iter(e.lin))] for e in row] for row in vars3])


METHODS = ("joint", "alternation")


@dataclass(frozen=True)
class SphereGraspOptions:
    """How :func:`optimize_sphere_grasp` moves the contacts: ``method`` (``"joint"`` or
    ``"alternation"``, :data:`METHODS`); the loop ends after ``max_outer`` accepted moves or
    ``time_limit`` seconds (None: none). Alternation: ``bmi_iter`` sequential-SDP iterations per step 2,
    objective ``-objective_weight * r``, seeded ``seed`` + the try's number; it stops at a relative gain
    below ``rel_tol``. Joint: the first trust region ``step`` (radians); it stops below ``min_step``."""

    method: str = "joint"
    max_outer: int = 60
    bmi_iter: int = 8
    objective_weight: float = 10.0
    rel_tol: float = 1e-3
    step: float = 0.1
    min_step: float = 1e-4
    seed: int = 0
    time_limit: float | None = None


@dataclass(frozen=True)
class _Sphere:
    """The constant description: the sphere's ``radius``, the friction ``mu`` and ``n_edges`` cone edges,
    the Q1 weight ``Q_w``."""

    mu: float
    n_edges: int
    radius: float
    Q_w: object

    def grasp(self, P, U, W) -> _SphereGrasp:
        """The grasp of points ``P`` and tangent frames ``U``, ``W`` (rows), certified by step 1."""
        V = sphere_wrenches(P, U, W, self.mu, self.n_edges, self.radius)
        return _SphereGrasp(P, U, W, V, sos_q1_bound(V, self.Q_w))


@dataclass
class _SphereGrasp:
    """Contact points ``P`` and tangent frames ``U``, ``W`` (rows), their wrench vertices ``V`` and the
    step-1 certificate ``cert`` (:class:`SOSBound`) of exactly this grasp."""

    P: np.ndarray
    U: np.ndarray
    W: np.ndarray
    V: np.ndarray
    cert: SOSBound


@dataclass
class _Move:
    """A proposed move: the moved points and frames ``(P, U, W)`` (None: it failed, ``message`` says why),
    the SDP calls it spent, the solver's ``status`` and (joint step) the bound the linearization predicts."""

    moved: tuple | None
    calls: int
    status: str | None
    predicted: float = 0.0
    message: str = ""


def _start_grasp(points, frames, mu, n_edges, radius, Q_w) -> tuple[_Sphere, _SphereGrasp]:
    """The sphere and the certified start grasp: ``points`` projected onto the sphere, ``frames`` (default:
    a fixed frame per normal) made orthonormal; InputError for bad input or a start without a positive
    SOS bound."""
    P = np.asarray(points, float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2:
        raise InputError(f"points must be (m, 3) with m >= 2, got {P.shape}")
    if not (mu > 0 and np.isfinite(mu)) or n_edges < 3:
        raise InputError("need mu > 0 and n_edges >= 3")
    if frames is None:
        C = P / np.linalg.norm(P, axis=1, keepdims=True)
        U, W = map(np.array, zip(*(tangent_frame(c) for c in C)))
    else:
        U, W = (np.asarray(f, float) for f in frames)
    sphere = _Sphere(mu, n_edges, radius, Q_w)
    start = sphere.grasp(*_snap(P, U, W, radius))
    if not np.isfinite(start.cert.r) or start.cert.r <= 0:
        raise InputError(f"the start grasp has no positive SOS bound (r = {start.cert.r}, {start.cert.status})")
    return sphere, start


class _Alternation:
    """Algorithm 2's step 2: a BMI in the contacts with the multipliers ``L2`` of step 1 fixed; a move is
    kept when it raises the certified bound, and the loop stops at the first that does not or at a
    relative gain below ``rel_tol``."""

    def __init__(self, opts: SphereGraspOptions):
        self.opts = opts

    def propose(self, sphere: _Sphere, cur: _SphereGrasp, it: int, tries: int) -> _Move:
        o = self.opts
        prog, _, cvars = build_contact_bmi(cur.cert.G, sphere.Q_w, len(cur.P), sphere.mu, sphere.n_edges,
                                           sphere.radius)
        bmi = solve_bmi(prog, objective_weight=o.objective_weight, max_iter=o.bmi_iter, tol=1e-4, feas_tol=1e-4,
                        randomize=False, seed=o.seed + tries)
        if bmi.x is None:
            return _Move(None, bmi.sdp_calls + 1, bmi.status,
                         message=f"step 2 returned no point ({bmi.status}: {bmi.message})")
        moved = _snap(*(_values(bmi.x, [c[k] for c in cvars]) for k in range(3)), sphere.radius)
        return _Move(moved, bmi.sdp_calls + 1, bmi.status)

    def judge(self, old: float, new: float, move: _Move, it: int) -> tuple[bool, bool, str | None]:
        """(accepted, stop, message or None) for the bound ``new`` after ``old`` at move ``it + 1``."""
        if not (np.isfinite(new) and new > old):
            return False, True, f"step 2 did not improve the certified bound at move {it + 1} ({new:.6g} < {old:.6g})"
        gain = (new - old) / old
        if gain < self.opts.rel_tol:
            return True, True, f"converged: relative gain {gain:.2e} < {self.opts.rel_tol:g} at move {it + 1}"
        return True, False, None


class _JointSteps:
    """Multipliers and contacts moved together (:func:`joint_step`, one SDP on the linearized BMI) in a
    trust region of rigid rotations: it doubles on good agreement (ratio > 0.75), halves on poor (< 0.25),
    quarters on a rejected move; the loop stops when it is below ``min_step`` radians."""

    def __init__(self, opts: SphereGraspOptions):
        self.opts, self.step = opts, opts.step

    def propose(self, sphere: _Sphere, cur: _SphereGrasp, it: int, tries: int) -> _Move:
        omega, predicted, status = joint_step(cur.V, cur.cert.G, len(cur.P), self.step, sphere.Q_w)
        if omega is None:
            return _Move(None, 2, status, message=f"joint step SDP failed ({status}) at move {it + 1}")
        R = [rotvec_matrix(o) for o in omega]
        return _Move(tuple(np.einsum("kij,kj->ki", R, X) for X in (cur.P, cur.U, cur.W)), 2, status, predicted)

    def judge(self, old: float, new: float, move: _Move, it: int) -> tuple[bool, bool, str | None]:
        """(accepted, stop, message or None) for the bound ``new`` after ``old`` at move ``it + 1``; updates
        the trust region."""
        improved = bool(np.isfinite(new) and new > old)
        if not improved:
            self.step /= 4.0
        else:
            ratio = (new - old) / max(move.predicted - old, 1e-15)
            self.step = min(2.0 * self.step, 0.5) if ratio > 0.75 else (self.step / 2.0 if ratio < 0.25
                                                                        else self.step)
        stop = self.step < self.opts.min_step
        message = (f"converged: trust region {self.step:.1e} rad < {self.opts.min_step:g} after "
                   f"{it + int(improved)} moves") if stop else None
        return improved, stop, message


def optimize_sphere_grasp(points, mu: float = 0.5, n_edges: int = 4, *, radius: float = 1.0, Q_w=None,
                          frames=None, options: SphereGraspOptions | None = None, callback=None,
                          **settings) -> SphereGraspResult:
    """Maximize the SOS lower bound of Q1 over ``m`` contacts on a sphere of ``radius``.

    Start from ``points`` (projected onto the sphere) with tangent frames ``frames = (U, W)`` (default:
    a fixed frame per normal) -- they should be a force-closure grasp (positive SOS bound). ``options``
    (:class:`SphereGraspOptions`; its fields may also be given as keywords, ``method="alternation"``,
    ``time_limit=...``) say how the contacts move; ``callback`` sees every accepted grasp.

    ``method = "alternation"`` is Algorithm 2: step 1 (:func:`sos_q1_bound`) gives ``r`` and ``L2``;
    step 2 (:func:`build_contact_bmi` + :func:`rexfs.bmi.solve_bmi`, ``bmi_iter`` sequential-SDP
    iterations, objective ``-objective_weight * r``) moves the contacts with ``L2`` fixed; the BMI's
    point is snapped onto the sphere / orthonormal frames. It stops after a rejected move or a relative
    gain below ``rel_tol``. With ``L2`` fixed it stalls where the best multipliers change with the
    contacts (measured: 113/128/119 degrees for the 0/60/150 start, see ``scripts/q1_sphere.py``).

    ``method = "joint"`` (default) moves multipliers and contacts together, as Algorithm 3 does, but by
    trust-region steps on the linearized BMI (:func:`joint_step`, one SDP) instead of a bisection over
    full BMIs: each rotated grasp is re-certified exactly by step 1, accepted only if the bound rises;
    the region doubles on good agreement (ratio > 0.75), halves on poor, quarters on rejection; it
    stops when the region is below ``min_step`` radians.

    Both: every reported bound is an SOS certificate of the exact grasp reported, the history is
    monotone, and the loop also ends after ``max_outer`` accepted moves or ``time_limit`` seconds.
    """
    opts = replace(options or SphereGraspOptions(), **settings)
    if opts.method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {opts.method!r}")
    start = time.perf_counter()
    sphere, cur = _start_grasp(points, frames, mu, n_edges, radius, Q_w)
    strategy = _JointSteps(opts) if opts.method == "joint" else _Alternation(opts)
    return _improve(sphere, cur, strategy, opts, start, callback)


def _improve(sphere: _Sphere, cur: _SphereGrasp, strategy, opts: SphereGraspOptions, start: float,
             callback) -> SphereGraspResult:
    """The loop of :func:`optimize_sphere_grasp` from the certified grasp ``cur``: ``strategy`` proposes a
    move, step 1 certifies it, ``strategy`` judges it; accepted grasps are the history."""
    hist = [SphereGraspIteration(0, cur.cert.r, hull_q1(cur.V, sphere.Q_w).q1, cur.P, grasp_plane_angles(cur.P),
                                 "start", None, 0, time.perf_counter() - start)]
    if callback:
        callback(hist[-1])
    message, rejected, it, tries, status, calls = f"max_outer = {opts.max_outer} moves", 0, 0, 0, FEASIBLE, 1
    while it < opts.max_outer:
        if opts.time_limit is not None and time.perf_counter() - start > opts.time_limit:
            message, status = f"time limit {opts.time_limit} s", TIMEOUT
            break
        tries += 1
        move = strategy.propose(sphere, cur, it, tries)
        if move.moved is None:
            message = move.message
            break
        new = sphere.grasp(*move.moved)
        calls += move.calls
        accepted, stop, why = strategy.judge(cur.cert.r, new.cert.r, move, it)
        message = why or message
        if not accepted:
            rejected += 1
        else:
            it += 1
            cur = new
            hist.append(SphereGraspIteration(it, new.cert.r, hull_q1(new.V, sphere.Q_w).q1, new.P,
                                             grasp_plane_angles(new.P), opts.method, move.status, move.calls,
                                             time.perf_counter() - start))
            if callback:
                callback(hist[-1])
        if stop:
            break
    return SphereGraspResult(status, cur.P, (cur.U, cur.W), hist, calls, time.perf_counter() - start, message,
                             rejected)
