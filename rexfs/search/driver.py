"""The search driver: :func:`solve` finds the global optimum of REFS eq. (5) over the contact combinations.

``solve(problem, method)`` runs one of the methods registered in :mod:`.methods`, asking the entry
what it can do (ranking, certificates, parallel runs) instead of its name:

* ``paper``      -- steps 1-7 of REFS section III-C exactly as published (:mod:`.paper`);
* ``paper_sp2``  -- the same steps with Subproblem 2 in place of the Relaxed Problem for elimination
  (the paper's Fig. 15 experiment);
* ``exhaustive`` -- every combination, every vertex (:mod:`.exhaustive`, the test reference);
* ``modified``   -- the Modified Relaxed Problem in place of both LPs and SOCPs (section IV-C): a
  fast sub-optimal search whose value bounds its contacts' true rho from above;
* ``fast``       -- the certified search with dual support bounds over candidate-cluster tuples
  (:mod:`.fast`): the same optimum as ``paper`` and ``exhaustive``, orders of magnitude sooner, with
  a certificate (:mod:`rexfs.search.certificate`) and the ``top`` K combinations ranked;
* ``auto``       -- the best available method (``fast``).

and returns a :class:`rexfs.search.result.SearchResult`.

Stopped early -- ``deadline`` passed or an interrupt requested (:mod:`.progress`) -- every method
returns its anytime answer instead of raising: status ``timeout`` or ``interrupted``, the incumbent
(its exact Subproblem 1 value and contacts; none yet: rho None), ``lower_bound`` (proved over all
combinations), ``gap`` = (rho - lower_bound) / rho and ``stopped_after_s``; no certificate. A method
that traces its progress (``fast``) adds ``trace`` to the result's extra keys, finished or not:
``time_s`` (since the search started), ``incumbent`` (the best rho found then, in the problem's units;
None: none yet) and ``lower_bound`` (proved then), see :meth:`rexfs.search.fast.FastSearch.trace_point`.
"""

from __future__ import annotations

import itertools
import math
import numbers
import time
from functools import partial

import numpy as np

from ..errors import InputError
from ..problem.grasp_problem import GraspProblem
from .result import GraspEvaluation, MethodOutcome, SearchResult, _num
from ..solvers.status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL
from .subproblems import RelaxedLP
from ..problem.scaling import UnitScaling
from .common import DEFAULT_TOL, break_ties, evaluate, evaluate_scaled, tie_order, within
from .progress import Progress
from .certificate import build_certificate
from .arguments import check_search_args
from .methods import Method, choices

__all__ = ["check_deadline", "solve"]


def _dismiss_unresolved(problem, unresolved, best, tol, counters):
    """A combination whose solver failed matters only if it might beat ``best``: bound it from below
    by the Relaxed Problem at every vertex; keep only those the bound cannot dismiss."""
    if not unresolved or not np.isfinite(best):
        return list(unresolved)
    lp = RelaxedLP(problem.data, problem.fingers)
    left = []
    for t in unresolved:
        lb = 0.0
        for w in problem.wrench_set.vertices:
            s = lp.solve(np.asarray(t), w)
            counters["lp"] = counters.get("lp", 0) + 1
            if s.status == INFEASIBLE:
                lb = np.inf
                break
            if s.status == OPTIMAL:
                lb = max(lb, s.value)
        if within(lb, best, tol):
            left.append(t)
    return left


def _stopped_result(problem, name: str, out: MethodOutcome, unresolved: list, counters: dict, timings: dict,
                    t0: float, force: float) -> SearchResult:
    """The anytime answer of a search stopped early (see the module docstring); ``out`` is in the
    search's internal units, ``force`` their scale (:mod:`rexfs.problem.scaling`)."""
    lower = 0.0 if unresolved else float(out.lower_bound) * force  # a failed combination may be below anything
    extra = {"lower_bound": lower, "gap": None, "stopped_after_s": time.perf_counter() - t0}
    if not out.ties or not np.isfinite(out.best):
        timings["total"] = time.perf_counter() - t0
        return SearchResult(out.stopped, name, None, (), None, counters, timings, [], out.message, unresolved, extra)
    chosen = sorted(tuple(int(c) for c in t) for t in out.ties)[0]
    ev = evaluate(problem, chosen, total=False)
    counters["socp_final"] = ev.socp
    rho = ev.rho if ev.rho is not None else float(out.best) * force
    lower = min(lower, rho)
    extra.update(lower_bound=lower, gap=(rho - lower) / rho if rho > 0 else 0.0)
    timings["total"] = time.perf_counter() - t0
    return SearchResult(out.stopped, name, float(rho), chosen, ev, counters, timings, [], out.message,
                        unresolved, extra)


def solve(problem: GraspProblem, method: str = "auto", *, tol: float = DEFAULT_TOL, progress: bool = False,
          criterion: str = "max", top: int = 1, deadline: float | None = None, jobs: int = 1,
          dask=None) -> SearchResult:
    """Global optimum of REFS eq. (5) over the candidates, by ``method``; with ``top`` > 1 (a ranking
    method) the ``top`` best combinations, ranked, each certified; ``jobs`` > 1 spreads a parallel
    method over worker processes (the others run in one); ``dask``, a ``dask.distributed.Client``,
    splits the search across its cluster's workers instead (a method with that capability:
    :mod:`.dask_search`; the same answer, counters ``dask_workers`` and ``dask_units``).

    The search runs in the unit scaling of :mod:`rexfs.problem.scaling` (the answer does not depend on the
    units of positions and wrenches); the result is in the problem's own units. Ranking: by rho,
    values within ``tol`` are ties, broken by the total-force criterion (rank 1, section IV-A), then
    by the smallest index tuple.

    ``progress``: progress on stderr (a bar with the combinations left and the bound gap on a
    terminal, a line every ~10 s elsewhere, see :mod:`rexfs.reporters`); ``deadline``: None (no limit)
    or the ``time.monotonic()`` value, in seconds, past which the anytime answer is returned (status
    ``timeout``) -- a point in time, not a duration: ``time.monotonic() + 10`` for ten seconds
    (:func:`check_deadline`)."""
    res = _search(problem, method, tol, progress, criterion, top, deadline, jobs, dask)
    res.problem = problem  # to_dict(), plot() and save() read the contacts' points, normals and mu
    return res


def check_deadline(deadline) -> None:
    """``deadline`` of :func:`solve`: None or a real number, a ``time.monotonic()`` value (one already past
    stops the search at its first check; +inf never passes). TypeError naming ``deadline`` for another
    type, InputError for NaN (no time ever compares past it: the limit would silently never hold)."""
    if deadline is None:
        return
    if isinstance(deadline, bool) or not isinstance(deadline, numbers.Real):
        raise TypeError(f"deadline must be None or a time.monotonic() value in seconds (e.g. time.monotonic() + 10), "
                        f"got {type(deadline).__name__} {deadline!r}")
    if math.isnan(deadline):
        raise InputError("must be a time.monotonic() value in seconds (None: no deadline), got nan", field="deadline")


def _search(problem: GraspProblem, method: str, tol: float, progress: bool, criterion: str, top: int,
            deadline: float | None, jobs: int, dask) -> SearchResult:
    """:func:`solve` without the problem attached to its result."""
    methods = choices()
    check_search_args(problem, method, tol, top, criterion, jobs, methods, dask)
    check_deadline(deadline)
    m = methods[method]
    t0 = time.perf_counter()
    scaling = UnitScaling.of(problem)
    if not np.abs(problem.wrench_set.vertices).any():
        return _zero_wrench_set(problem, m, top, t0)
    inner = scaling.problem(problem)
    _ = inner.data.blocks, inner.data.generator_blocks("circumscribed")
    t_setup = time.perf_counter() - t0
    kwargs = ({"top": top} if m.ranking else {}) | ({"jobs": jobs} if m.parallel and dask is None else {})
    search = m.search if dask is None else partial(m.distributed, client=dask)
    reporter = Progress(m.name, progress, deadline=deadline, total=problem.combinations)
    reporter.value_scale = scaling.force  # progress lines speak the problem's units
    try:
        out = search(inner, tol=tol, progress=reporter, criterion=criterion, **kwargs)
    finally:
        reporter.close()
    res = _result(problem, m, inner, scaling, out, tol, criterion, top, t0, t_setup)
    if out.trace:  # (s, best value, proved lower bound) in the search's units -> the problem's (None: no grasp yet)
        res.extra["trace"] = {"time_s": [float(t) for t, _, _ in out.trace],
                              "incumbent": [float(v * scaling.force) if np.isfinite(v) else None
                                            for _, v, _ in out.trace],
                              "lower_bound": [_num(b * scaling.force) for _, _, b in out.trace]}
    return res


def _result(problem: GraspProblem, m: Method, inner: GraspProblem, scaling: UnitScaling, out: MethodOutcome,
            tol: float, criterion: str, top: int, t0: float, t_setup: float) -> SearchResult:
    """The :class:`SearchResult` of a method's outcome ``out`` (internal units) in the problem's units."""
    name = m.name
    counters = out.counters
    if "warm_start_incumbent" in counters:
        counters["warm_start_incumbent"] *= scaling.force
    timings = {"setup": t_setup, "search": out.search_time}
    best = out.best
    if out.stopped:  # deadline or interrupt: the anytime answer, no certificate
        return _stopped_result(problem, name, out, list(out.unresolved), counters, timings, t0, scaling.force)
    unresolved = _dismiss_unresolved(inner, out.unresolved, best, tol, counters)
    if not np.isfinite(best):
        status = NUMERICAL_FAILURE if unresolved else INFEASIBLE
        msg = ("solver failures on %d combinations; no feasible combination found" % len(unresolved)
               if unresolved else "no combination of the candidates balances every vertex of W_R")
        res = SearchResult(status, name, None, (), None, counters, timings, [], msg, unresolved)
        if m.certificates:
            res.certificate = build_certificate(res, out.engine, scaling, [])
        return res
    t1 = time.perf_counter()
    ties = out.ties
    chosen = break_ties(inner, ties, tol, counters) if criterion == "max" else sorted(ties)[0]
    timings["tie_break"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    ev_inner = evaluate_scaled(inner, chosen)
    ev = scaling.evaluation(ev_inner)
    timings["final_evaluation"] = time.perf_counter() - t2
    timings["total"] = time.perf_counter() - t0
    counters["socp_final"] = ev.socp
    extra = {"criterion": criterion}
    if m.upper_bound:
        extra["rho_is_upper_bound"] = True
        extra["rho_socp"] = ev.rho  # the exact Subproblem 1 value of the returned contacts
    status = OPTIMAL if not unresolved else NUMERICAL_FAILURE
    msg = "" if not unresolved else (f"solver failed on {len(unresolved)} combination(s) that the relaxation "
                                     "cannot dismiss; the result is the best found, not certified")
    rho = best if m.upper_bound else (ev_inner.rho if ev_inner.rho is not None else best)
    if criterion == "total":
        rho = best
    rho *= scaling.force
    evaluations = [ev]
    if m.ranking:
        rest = [e for e in tie_order(out.ranked, tol) if e[1] != tuple(chosen)]
        ranked = ([(best, tuple(chosen))] + rest)[:top]
        if top > 1:
            extra["top"] = [{"rank": i + 1, "rho": float(v) * scaling.force, "contacts": list(c)}
                            for i, (v, c) in enumerate(ranked)]
            evaluations = [ev if tuple(c) == tuple(chosen) else evaluate(problem, c, total=False) for _, c in ranked]
    res = SearchResult(status, name, float(rho), tuple(chosen), ev, counters, timings, sorted(ties), msg,
                       unresolved, extra)
    if m.certificates:
        res.certificate = build_certificate(res, out.engine, scaling, evaluations)
    return res


def _zero_wrench_set(problem: GraspProblem, method: Method, top: int, t0: float) -> SearchResult:
    """W_R = {0}: zero forces balance it at every combination, so rho = 0 everywhere and the ranking
    is the index order (the total-force criterion is 0 too). The same answer for every method."""
    m, n, l, d = problem.fingers, problem.candidates.n, len(problem.wrench_set), problem.dim
    ranked = list(itertools.islice(itertools.combinations(range(n), m), top))

    def zero(c):  # f = 0 (and tau = 0, y = 0) at every vertex, exactly
        return GraspEvaluation(OPTIMAL, tuple(c), 0.0, np.zeros(l), 0, np.zeros((l, m, d)),
                               np.zeros((l, m)) if problem.contact.torsion else None,
                               np.zeros((l, problem.data.D)), 0.0)

    ev = zero(ranked[0])
    extra = {"criterion": "max"}
    if top > 1:
        extra["top"] = [{"rank": i + 1, "rho": 0.0, "contacts": list(c)} for i, c in enumerate(ranked)]
    timings = {"total": time.perf_counter() - t0}
    res = SearchResult(OPTIMAL, method.name, 0.0, ranked[0], ev, {"socp": 0}, timings, [ranked[0]],
                       "W_R is the zero wrench: every combination needs no force", [], extra)
    if method.certificates:
        res.certificate = build_certificate(res, None, UnitScaling.of(problem), [zero(c) for c in ranked])
    return res
