"""Combinatorial searches over contact combinations (REFS eq. 5).

``solve(problem, method)`` runs one of

* ``paper``      -- steps 1-7 of REFS section III-C exactly as published (:mod:`.paper`);
* ``paper_sp2``  -- the same steps with Subproblem 2 in place of the Relaxed Problem for elimination
  (the paper's Fig. 15 experiment);
* ``exhaustive`` -- every combination, every vertex (:mod:`.exhaustive`, the test reference);
* ``modified``   -- the Modified Relaxed Problem in place of both LPs and SOCPs (section IV-C): a
  fast sub-optimal search whose value bounds its contacts' true rho from above;
* ``fast``       -- the certified search with dual support bounds over candidate-cluster tuples
  (:mod:`.fast`): the same optimum as ``paper`` and ``exhaustive``, orders of magnitude sooner, with
  a certificate (:mod:`rexfs.certificate`) and the ``top`` K combinations ranked;
* ``auto``       -- the best available method (``fast``).

and returns a :class:`rexfs.result.SearchResult`.

Stopped early -- ``deadline`` passed or an interrupt requested (:mod:`.progress`) -- every method
returns its anytime answer instead of raising: status ``timeout`` or ``interrupted``, the incumbent
(its exact Subproblem 1 value and contacts; none yet: rho None), ``lower_bound`` (proved over all
combinations), ``gap`` = (rho - lower_bound) / rho and ``stopped_after_s``; no certificate.
"""

from __future__ import annotations

import time

import numpy as np

from ..problem import GraspProblem
from ..result import SearchResult
from ..solvers.status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL
from ..subproblems import RelaxedLP
from . import exhaustive, fast, paper
from .common import DEFAULT_TOL, break_ties, evaluate, within
from .progress import Progress
from ..certificate import build_certificate

METHODS = {
    "paper": paper.search,
    "exhaustive": exhaustive.search,
    "modified": paper.search_modified,
    "paper_sp2": paper.search_sp2_elimination,
    "fast": fast.search,
}
AUTO = "fast"


def method_names() -> tuple:
    return ("auto", *METHODS)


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


def _stopped_result(problem, name: str, out: dict, unresolved: list, counters: dict, timings: dict,
                    t0: float) -> SearchResult:
    """The anytime answer of a search stopped early (see the module docstring)."""
    lower = 0.0 if unresolved else float(out["lower_bound"])  # a failed combination may be below anything
    extra = {"lower_bound": lower, "gap": None, "stopped_after_s": time.perf_counter() - t0}
    if not out["ties"] or not np.isfinite(out["best"]):
        timings["total"] = time.perf_counter() - t0
        return SearchResult(out["stopped"], name, None, (), None, counters, timings, [], out["message"], unresolved,
                            extra)
    chosen = sorted(tuple(int(c) for c in t) for t in out["ties"])[0]
    ev = evaluate(problem, chosen, total=False)
    counters["socp_final"] = ev.socp
    rho = ev.rho if ev.rho is not None else float(out["best"])
    lower = min(lower, rho)
    extra.update(lower_bound=lower, gap=(rho - lower) / rho if rho > 0 else 0.0)
    timings["total"] = time.perf_counter() - t0
    return SearchResult(out["stopped"], name, float(rho), chosen, ev, counters, timings, [], out["message"],
                        unresolved, extra)


def solve(problem: GraspProblem, method: str = "auto", *, tol: float = DEFAULT_TOL, progress: bool = False,
          criterion: str = "max", top: int = 1, deadline: float | None = None, jobs: int = 1) -> SearchResult:
    """Global optimum of REFS eq. (5) over the candidates, by ``method``; with ``top`` > 1 (method
    ``fast``) the ``top`` best combinations, ranked, each certified; ``jobs`` > 1 spreads the fast
    search over worker processes."""
    name = AUTO if method == "auto" else method
    if name not in METHODS:
        raise ValueError(f"unknown search method {method!r}; choose one of {', '.join(method_names())}")
    if top != 1 and name != "fast":
        raise ValueError("top > 1 needs method 'fast' (or 'auto')")
    if criterion not in ("max", "total"):
        raise ValueError(f"unknown criterion {criterion!r} (max, total)")
    t0 = time.perf_counter()
    _ = problem.data.blocks, problem.data.generator_blocks("circumscribed")
    t_setup = time.perf_counter() - t0
    kwargs = {"top": top, "jobs": jobs} if name == "fast" else {}
    out = METHODS[name](problem, tol=tol, progress=Progress(name, progress, deadline=deadline), criterion=criterion,
                        **kwargs)
    counters = out["counters"]
    timings = {"setup": t_setup, "search": out["search_time"]}
    best = out["best"]
    if out.get("stopped"):  # deadline or interrupt: the anytime answer, no certificate
        return _stopped_result(problem, name, out, list(out["unresolved"]), counters, timings, t0)
    unresolved = _dismiss_unresolved(problem, out["unresolved"], best, tol, counters)
    if not np.isfinite(best):
        status = NUMERICAL_FAILURE if unresolved else INFEASIBLE
        msg = ("solver failures on %d combinations; no feasible combination found" % len(unresolved)
               if unresolved else "no combination of the candidates balances every vertex of W_R")
        res = SearchResult(status, name, None, (), None, counters, timings, [], msg, unresolved)
        if name == "fast":
            res.certificate = build_certificate(problem, res, out["engine"], tol, [])
        return res
    t1 = time.perf_counter()
    ties = out["ties"]
    chosen = break_ties(problem, ties, tol, counters) if criterion == "max" else sorted(ties)[0]
    timings["tie_break"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    ev = evaluate(problem, chosen)
    timings["final_evaluation"] = time.perf_counter() - t2
    timings["total"] = time.perf_counter() - t0
    counters["socp_final"] = ev.socp
    extra = {"criterion": criterion}
    if name == "modified":
        extra["rho_is_upper_bound"] = True
        extra["rho_socp"] = ev.rho  # the exact Subproblem 1 value of the returned contacts
    status = OPTIMAL if not unresolved else NUMERICAL_FAILURE
    msg = "" if not unresolved else (f"solver failed on {len(unresolved)} combination(s) that the relaxation "
                                     "cannot dismiss; the result is the best found, not certified")
    rho = best if name == "modified" else (ev.rho if ev.rho is not None else best)
    if criterion == "total":
        rho = best
    evaluations = [ev]
    if name == "fast":
        ranked = [(best, tuple(chosen))] + [(v, c) for v, c in out["ranked"] if tuple(c) != tuple(chosen)]
        ranked = ranked[:top]
        if top > 1:
            extra["top"] = [{"rank": i + 1, "rho": float(v), "contacts": list(c)} for i, (v, c) in enumerate(ranked)]
            evaluations = [ev if tuple(c) == tuple(chosen) else evaluate(problem, c, total=False) for _, c in ranked]
    res = SearchResult(status, name, float(rho), tuple(chosen), ev, counters, timings, sorted(ties), msg,
                       unresolved, extra)
    if name == "fast":
        res.certificate = build_certificate(problem, res, out["engine"], tol, evaluations)
    return res
