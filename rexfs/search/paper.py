"""The REFS branch-and-bound, steps 1-7 of section III-C, as published (Fig. 3).

``LIST`` holds every combination; ``rho_hat`` is the incumbent (best known feasible value),
``lower[k]`` the best known lower bound of combination k. Each pass solves the bounding LP at every
combination still in the LIST for the vertex ``j_hat`` that was worst for the last exactly solved
combination (step 4), eliminates the combinations whose bound exceeds the incumbent, then solves
Subproblem 1 for the combination with the least bound (steps 5-6), until every bound in the LIST is
within ``tol`` of the incumbent (step 7).

Implementation choices the paper leaves open (the algorithm is otherwise unchanged):

* a bounding LP already solved for the same (combination, vertex) is not solved again;
* step 5 picks among combinations whose Subproblem 1 has not been solved yet;
* Subproblem 1 in step 6 starts with vertex ``j_hat`` and stops early once a vertex is infeasible or
  exceeds the incumbent (the early exit the paper's counters N_sdp_j, j < l, describe);
* eliminating compares with a relative tolerance ``tol`` (solver accuracy), and the combinations left
  within ``tol`` of the optimum at the end are solved exactly to find the ties.

The same procedure with the Modified Relaxed Problem in place of both the Relaxed Problem and
Subproblem 2 is the ``modified`` method (section IV-C), see :func:`search_modified`.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import InputError
from ..problem.grasp_problem import GraspProblem
from ..solvers.status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL
from .subproblems import RelaxedLP, Subproblem2, linearized_subproblem1, subproblem1
from .combinations import all_combinations
from .common import margin, within
from .progress import Progress, SearchStopped
from .result import MethodOutcome


def branch_and_bound(problem: GraspProblem, exact, bound_lp: RelaxedLP, *, tol: float, progress: Progress,
                     proves_bounds: bool = True) -> dict:
    """Steps 1-7. ``exact(idx, order, bound)`` returns a Subproblem1Result. Stopped early (deadline,
    interrupt: ``stopped``), the lower bound it returns is the least bound left in the LIST (0 while
    some combination is unbounded, and always 0 when the bounding LP is not a lower bound:
    ``proves_bounds`` false, the Modified Relaxed Problem)."""
    V = problem.wrench_set.vertices
    l = len(V)
    t0 = time.perf_counter()
    combos = all_combinations(problem.candidates.n, problem.fingers)  # Step 1: the LIST
    C = len(combos)
    alive = np.ones(C, bool)
    solved = np.zeros(C, bool)  # Subproblem 1 attempted
    lower = np.zeros(C)
    value = np.full(C, np.nan)
    relaxed: dict[int, np.ndarray] = {}
    counters = {"socp": 0, "lp": 0, "combinations": C, "subproblem1": 0, "passes": 0,
                "eliminated_by_lp": 0, "lp_failures": 0}
    unresolved = []
    incumbent = np.inf

    def state():  # the progress bar's (combinations left, gap to the least bound of those left)
        left = alive & ~solved
        lb = min(incumbent, lower[left].min()) if left.any() else incumbent
        return int(left.sum()), (incumbent - lb) / incumbent if np.isfinite(incumbent) and incumbent > 0 else None

    def run_exact(k, order, bound):
        counters["subproblem1"] += 1
        r = exact(combos[k], order, bound)
        counters["socp"] += r.solves
        solved[k] = True
        if r.status == NUMERICAL_FAILURE:
            unresolved.append(tuple(combos[k].tolist()))
        if r.status != OPTIMAL:
            alive[k] = False
            return None
        lower[k] = value[k] = r.value
        return r

    try:
        # Steps 2-3: the first feasible combination of the LIST gives the first incumbent
        j_hat = None
        for k in range(C):
            progress(lambda: f"looking for a first feasible combination: {k}/{C}", state)
            r = run_exact(k, range(l), np.inf)
            if r is not None:
                incumbent, j_hat = r.value, r.worst
                break
        if j_hat is None:
            return MethodOutcome(np.inf, [], unresolved, counters, time.perf_counter() - t0)

        while True:
            counters["passes"] += 1
            # Step 4: bounding LP at vertex j_hat for every combination in the LIST
            rel = relaxed.setdefault(j_hat, np.full(C, np.nan))
            todo = np.flatnonzero(alive & np.isnan(rel))
            w = V[j_hat]
            for count, k in enumerate(todo):
                s = bound_lp.solve(combos[k], w)
                counters["lp"] += 1
                if s.status == INFEASIBLE:
                    rel[k] = np.inf
                    alive[k] = False
                    counters["eliminated_by_lp"] += 1
                elif s.status == NUMERICAL_FAILURE:
                    rel[k] = 0.0  # no information; keep the combination
                    counters["lp_failures"] += 1
                else:
                    rel[k] = s.value
                    if s.value > lower[k]:
                        lower[k] = s.value
                    if not within(lower[k], incumbent, tol):
                        alive[k] = False
                        counters["eliminated_by_lp"] += 1
                progress(lambda: f"pass {counters['passes']}: LP {count + 1}/{len(todo)} at vertex {j_hat}, "
                                 f"incumbent {incumbent * progress.value_scale:.6g}, {int(alive.sum())} alive", state)
            # Steps 5-6: Subproblem 1 at the combination with the least bound
            while True:
                progress(lambda: f"pass {counters['passes']}: Subproblem 1, incumbent {incumbent * progress.value_scale:.6g}",
                         state)
                cand = np.flatnonzero(alive & ~solved)
                if len(cand) == 0:
                    break
                k_hat = cand[np.argmin(rel[cand])]
                order = [j_hat] + [j for j in range(l) if j != j_hat]
                r = run_exact(k_hat, order, incumbent * (1 + tol))
                if r is None:
                    continue  # eliminated: back to step 5
                j_hat = r.worst
                incumbent = min(incumbent, r.value)
                break
            # Step 7: stop when every bound left in the LIST is within tol of the incumbent
            alive &= lower <= incumbent + margin(incumbent, tol)
            left = alive & ~solved
            if not left.any() or lower[left].min() >= incumbent - margin(incumbent, tol):
                break
        # the combinations left within tol are solved exactly (ties)
        for k in np.flatnonzero(alive & ~solved):
            progress(lambda: f"solving the combinations tied with {incumbent * progress.value_scale:.6g}", state)
            r = run_exact(k, range(l), incumbent * (1 + tol))
            if r is not None:
                incumbent = min(incumbent, r.value)
        keep = alive & solved & (value <= incumbent + margin(incumbent, tol))
        ties = [tuple(combos[k].tolist()) for k in np.flatnonzero(keep)]
    except SearchStopped as e:
        # combinations never bounded count 0; those still in the LIST count their best bound
        left = alive & ~solved
        if not proves_bounds:
            lb = 0.0
        else:
            lb = min(incumbent, float(lower[left].min())) if left.any() else incumbent
        keep = solved & (value <= incumbent + margin(incumbent, tol))
        return MethodOutcome(incumbent, [tuple(combos[k].tolist()) for k in np.flatnonzero(keep)], unresolved,
                             counters, time.perf_counter() - t0, e.status, str(e), lb)
    return MethodOutcome(incumbent, ties, unresolved, counters, time.perf_counter() - t0)


def search(problem: GraspProblem, *, tol: float, progress: Progress, criterion: str = "max") -> MethodOutcome:
    sp2 = Subproblem2(problem.data, problem.fingers, criterion)
    V = problem.wrench_set.vertices
    exact = lambda idx, order, bound: subproblem1(sp2, idx, V, order=order, bound=bound)  # noqa: E731
    return branch_and_bound(problem, exact, RelaxedLP(problem.data, problem.fingers), tol=tol, progress=progress)


class _Subproblem2Bound:
    """Subproblem 2 in the bounding role of step 4 (the paper's Fig. 15 experiment)."""

    def __init__(self, sp2: Subproblem2):
        self.sp2 = sp2

    def solve(self, idx, w):
        return self.sp2.solve(idx, w)


def search_sp2_elimination(problem: GraspProblem, *, tol: float, progress: Progress, criterion: str = "max") -> MethodOutcome:
    """Steps 1-7 with Subproblem 2 in place of the Relaxed Problem in step 4 (REFS Fig. 15):
    elimination by exact SOCPs instead of LP bounds. Its ``lp`` counter then counts SOCPs too."""
    sp2 = Subproblem2(problem.data, problem.fingers, criterion)
    bound = _Subproblem2Bound(Subproblem2(problem.data, problem.fingers, criterion))
    V = problem.wrench_set.vertices
    exact = lambda idx, order, bound_: subproblem1(sp2, idx, V, order=order, bound=bound_)  # noqa: E731
    out = branch_and_bound(problem, exact, bound, tol=tol, progress=progress)
    c = out.counters
    c["socp_elimination"] = c.pop("lp")  # step 4's solves were SOCPs
    c["lp"] = 0
    c["socp"] += c["socp_elimination"]
    return out


def search_modified(problem: GraspProblem, *, tol: float, progress: Progress, criterion: str = "max") -> MethodOutcome:
    """Section IV-C: the Modified Relaxed Problem in place of both Subproblem 2 and the Relaxed Problem.
    Returns the optimum of the Linearized Subproblem 1 -- an upper bound of the true rho of its contacts.
    Only ``criterion = "max"``: its LPs bound the largest contact force, so the total-force criterion
    (section IV-A) is refused (:class:`~rexfs.errors.InputError`) rather than silently replaced."""
    if criterion != "max":
        raise InputError(f"criterion {criterion!r} is not available with method 'modified' (only 'max')",
                         field="criterion")
    lp = RelaxedLP(problem.data, problem.fingers, modified=True)
    V = problem.wrench_set.vertices
    exact = lambda idx, order, bound: linearized_subproblem1(lp, idx, V, order=order, bound=bound)  # noqa: E731
    out = branch_and_bound(problem, exact, lp, tol=tol, progress=progress, proves_bounds=False)
    c = out.counters
    c["lp"] += c.pop("socp")  # the "exact" solves were LPs too
    c["socp"] = 0
    return out
