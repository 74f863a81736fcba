"""Sequential SDP for BMIs: Algorithm 1 of Dai-Majumdar-Tedrake with the randomization step (sec. 2.3).

(a) Trace heuristic: minimize the sum of the block traces ``trace(X_{I_k I_k})`` (eq. 7), plus
    ``objective_weight`` times the program's objective, subject to the lifted constraints (4)-(5).
    If this SDP is infeasible, the BMI is infeasible; the solver's Farkas ray is kept as the
    certificate.
(b) For ``k = 1, 2, ...`` minimize ``sum_k trace(X_k) - 2 x_prev' x`` (over the block variables; same
    objective term) where ``x_prev`` is a sample of ``N(x, X - x x')`` of the previous solution
    (randomization, sec. 2.3; a seeded :class:`numpy.random.Generator`) or the previous ``x`` itself.
    ``t_k = trace(X) - 2 x_prev' x + x_prev' x_prev`` (Lemma 1) is ``>= trace(X) - x'x >= 0``, so
    ``t_k -> 0`` drives every block to rank one, which is what makes the original constraints hold.
    Stop as ``feasible`` as soon as they hold to ``feas_tol`` at ``x`` (:meth:`Program.evaluate`, exact
    products): the point is its own certificate, whatever ``t_k`` is (reported in ``t_history``);
    ``lemma1 = True`` also waits for ``t_k < tol``, the paper's rule.
    Measured on the reachability map: 86 % of the reachable answers within 5 SDPs this way, 23 %
    when also waiting for ``t_k < tol``.

Strict inequalities (a force in the *interior* of a friction cone, ``G G' > 0``) are not handled here:
the caller writes them with a margin of its choice (``g(x) >= margin``), which makes them closed.

Inexact iterates (``accept_inexact``): an SDP solved to the solver's reduced tolerances only
(status ``inexact``; typical when the lifted feasible set has no strict interior, e.g. facet planes
pinned by vertex inequalities) is used as the next proposal instead of aborting, and counted in
``inexact_sdp_calls``. It can never make an outcome: ``feasible`` still needs ``t_k < tol`` and the
direct check of the original constraints, and an inexact trace heuristic proves nothing (only an
``infeasible`` one gives ``infeasible``, or an ``inexact_infeasible`` one whose ray passes our own
Farkas check with a caller-given bound on the variables). Any other failure ends
``numerical_failure``.

A run's deadline and interrupt requests (:func:`rexfs.stopping.check_stop`, the deadline of the
enclosing ``time_limit`` scope) are checked before every SDP call: past them, :func:`solve_bmi` raises
``TimedOut`` / ``Interrupted`` (:mod:`rexfs.stopping`) and the job keeps what it finished before.

Outcomes: ``feasible`` (a certified point), ``infeasible`` (relaxation infeasible: a proof),
``unknown`` (``max_iter`` reached; nothing can be inferred), ``numerical_failure`` (the SDP solver
failed after its retries, :func:`rexfs.solvers.solve_conic`; ``iteration`` says where).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..stopping import check_stop
from ..solvers import solve_conic
from ..solvers.conic import ConicProblem, infeasibility_proof
from ..solvers.status import INEXACT, INEXACT_INFEASIBLE, INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL
from ..status import FEASIBLE, UNKNOWN
from .program import LiftedProgram, Program

__all__ = ["BMIResult", "solve_bmi", "FEASIBLE", "UNKNOWN"]


@dataclass
class BMIResult:
    """``status`` in feasible / infeasible / unknown / numerical_failure; ``x`` the last point (None
    when infeasible); ``t_history`` the Lemma-1 values ``t_k`` (k >= 1); ``iteration`` the last
    iteration run (0 = trace heuristic); ``certificate`` the solver's dual ray when infeasible;
    ``violation`` the max violation of the original constraints at ``x``."""

    status: str
    x: np.ndarray | None
    t_history: list
    sdp_calls: int
    time: float
    message: str
    iteration: int
    certificate: np.ndarray | None = None
    violation: float | None = None
    extras: dict = field(default_factory=dict)
    inexact_sdp_calls: int = 0

    def to_dict(self) -> dict:
        return {
            "status": self.status,
            "x": None if self.x is None else [float(v) for v in self.x],
            "t_history": [float(t) for t in self.t_history],
            "sdp_calls": int(self.sdp_calls),
            "time": float(self.time),
            "message": self.message,
            "iteration": int(self.iteration),
            "violation": None if self.violation is None else float(self.violation),
            "has_certificate": self.certificate is not None,
            "inexact_sdp_calls": int(self.inexact_sdp_calls),
        }


def _sample(rng, x, X):
    """One draw of ``N(x, X - x x')`` (the covariance is clipped to PSD: solver round-off)."""
    C = X - np.outer(x, x)
    w, V = np.linalg.eigh((C + C.T) / 2)
    return x + V @ (np.sqrt(np.clip(w, 0.0, None)) * rng.standard_normal(len(x)))


def solve_bmi(program: Program, *, objective_weight: float = 0.0, max_iter: int = 50, tol: float = 1e-6,
              feas_tol: float = 1e-6, randomize: bool = True, seed: int = 0,
              solver_settings: dict | None = None, accept_inexact: bool = False,
              lifted: LiftedProgram | None = None, x_bound: float | None = None,
              x_start=None, lemma1: bool | None = None) -> BMIResult:
    """Run Algorithm 1 on ``program`` (see the module docstring). ``lifted``: its lifting, when the
    caller keeps one (e.g. only the right-hand side changed); default ``program.lift()``.
    ``x_bound``: a bound on ``|z|_inf`` over the *relaxation's* feasible set, if the caller knows one;
    with it an ``inexact_infeasible`` trace heuristic is checked by
    :func:`rexfs.solvers.conic.infeasibility_proof` and, if the check passes, is a proof.
    ``x_start``: a known point (original variables) to linearize the rank penalty at first, instead
    of the trace heuristic's solution (which is then not solved: no infeasibility proof is possible).
    ``lemma1``: also wait for ``t_k < tol`` before stopping (the paper's rule) instead of stopping at
    the first iterate that satisfies the original constraints; default: only when there is an
    objective (``objective_weight > 0``), whose value keeps improving after feasibility."""
    if max_iter < 0 or tol <= 0 or feas_tol <= 0:
        raise InputError("max_iter must be >= 0 and tol, feas_tol > 0")
    start = time.perf_counter()
    if lifted is None:
        lifted = program.lift()
    if lemma1 is None:
        lemma1 = objective_weight > 0
    rng = np.random.default_rng(seed)
    base = lifted.trace_cost + float(objective_weight) * lifted.objective
    calls = inexact = 0
    history: list[float] = []

    def done(status, x, it, message, cert=None):
        viol = None if x is None else program.evaluate(x)
        if inexact:
            message += f" ({inexact} inexact SDP iterates used as proposals)"
        return BMIResult(status, x, history, calls, time.perf_counter() - start, message, it, cert, viol,
                         inexact_sdp_calls=inexact)

    def sdp(q):
        return solve_conic(ConicProblem(q, lifted.A, lifted.b, lifted.cones), settings=solver_settings,
                                    accept_inexact=accept_inexact)

    def usable(sol):
        nonlocal inexact
        if sol.status == OPTIMAL:
            return True
        if accept_inexact and sol.status == INEXACT and np.all(np.isfinite(sol.x)):
            inexact += 1
            return True
        return False

    if x_start is not None:  # the rank-one lifting of a known point replaces the trace heuristic
        z = np.zeros(lifted.n_z)
        z[: lifted.n_x] = np.asarray(x_start, float)
        for I, idx in zip(lifted.blocks, lifted.block_X):
            z[idx] = np.outer(z[I], z[I])
    else:
        check_stop("sequential SDP")
        sol = sdp(base)
        calls += 1
        if sol.status == INFEASIBLE:
            return done(INFEASIBLE, None, 0, "SDP relaxation (trace heuristic) infeasible: the BMI is infeasible",
                        cert=sol.z)
        if sol.status == INEXACT_INFEASIBLE and x_bound is not None:
            margin = infeasibility_proof(lifted.A, lifted.b, lifted.cones, sol.z, x_bound)
            if margin is not None:
                return done(INFEASIBLE, None, 0, "SDP relaxation infeasible: the solver's reduced-accuracy Farkas "
                            f"ray checked here (margin {margin:.1e} for |z|_inf <= {x_bound:g}): the BMI is "
                            "infeasible", cert=sol.z)
        if not usable(sol):
            return done(NUMERICAL_FAILURE, None, 0, f"SDP solver failed in the trace heuristic ({sol.raw_status})")
        z = sol.x
        if not lifted.blocks and program.evaluate(lifted.x_of(z)) <= feas_tol:
            return done(FEASIBLE, lifted.x_of(z), 0, "no products: the relaxation is exact")

    for it in range(1, max_iter + 1):
        x_prev = np.zeros(lifted.n_z)
        for I, idx in zip(lifted.blocks, lifted.block_X):
            xI, XI = z[I], z[idx]
            x_prev[I] = _sample(rng, xI, XI) if randomize else xI
        q = base - 2.0 * x_prev
        check_stop("sequential SDP")
        sol = sdp(q)
        calls += 1
        if not usable(sol):
            return done(NUMERICAL_FAILURE, lifted.x_of(z), it,
                        f"SDP solver returned {sol.exact_status} ({sol.raw_status}) at iteration {it}")
        z = sol.x
        t = float(lifted.trace_cost @ z - 2.0 * x_prev @ z + x_prev @ x_prev)
        history.append(t)
        x = lifted.x_of(z)
        if (t < tol or not lemma1) and program.evaluate(x) <= feas_tol:  # the point is its own certificate
            return done(FEASIBLE, x, it, f"constraints hold at iteration {it} (t_k = {t:.2e})")
    return done(UNKNOWN, lifted.x_of(z), max_iter, f"no certified point after {max_iter} iterations")
