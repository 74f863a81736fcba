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
                     proves_bounds: bool = True) -> MethodOutcome:
    """Steps 1-7. ``exact(idx, order, bound)`` returns a Subproblem1Result. Stopped early (deadline,
    interrupt: ``stopped``), the lower bound it returns is the least bound left in the LIST (0 while
    some combination is unbounded, and always 0 when the bounding LP is not a lower bound:
    ``proves_bounds`` false, the Modified Relaxed Problem)."""
    bb = _BranchAndBound(problem, exact, bound_lp, tol, progress)  # Step 1
    try:
        j_hat = bb.first_incumbent()  # Steps 2-3
        if j_hat is None:
            return MethodOutcome(np.inf, [], bb.unresolved, bb.counters, time.perf_counter() - bb.t0)
        while True:
            bb.counters["passes"] += 1
            rel = bb.bound_at_vertex(j_hat)  # Step 4
            j_hat = bb.solve_least_bound(rel, j_hat)  # Steps 5-6
            if bb.all_within_tolerance():  # Step 7
                break
        ties = bb.solve_ties()
    except SearchStopped as e:
        return bb.stopped(e, proves_bounds)
    return MethodOutcome(bb.incumbent, ties, bb.unresolved, bb.counters, time.perf_counter() - bb.t0)


class _BranchAndBound:
    """The state of one run of steps 1-7 (see the module docstring) and one method per step."""

    def __init__(self, problem: GraspProblem, exact, bound_lp: RelaxedLP, tol: float, progress: Progress):
        """Step 1: the LIST holds every combination, none bounded or solved yet."""
        self.exact, self.bound_lp, self.tol, self.progress = exact, bound_lp, tol, progress
        self.V = problem.wrench_set.vertices
        self.t0 = time.perf_counter()
        self.combos = all_combinations(problem.candidates.n, problem.fingers)  # the LIST
        C = self.C = len(self.combos)
        self.alive = np.ones(C, bool)
        self.solved = np.zeros(C, bool)  # Subproblem 1 attempted
        self.lower = np.zeros(C)
        self.value = np.full(C, np.nan)
        self.relaxed: dict[int, np.ndarray] = {}  # vertex -> the bounding LP's value per combination
        self.counters = {"socp": 0, "lp": 0, "combinations": C, "subproblem1": 0, "passes": 0,
                         "eliminated_by_lp": 0, "lp_failures": 0}
        self.unresolved = []
        self.incumbent = np.inf

    def state(self):
        """The progress bar's (combinations left, gap to the least bound of those left)."""
        left = self.alive & ~self.solved
        inc = self.incumbent
        lb = min(inc, self.lower[left].min()) if left.any() else inc
        return int(left.sum()), (inc - lb) / inc if np.isfinite(inc) and inc > 0 else None

    def run_exact(self, k, order, bound):
        """Subproblem 1 at combination ``k`` (vertices in ``order``, early exit above ``bound``); its
        result, or None when it is not optimal (the combination leaves the LIST)."""
        self.counters["subproblem1"] += 1
        r = self.exact(self.combos[k], order, bound)
        self.counters["socp"] += r.solves
        self.solved[k] = True
        if r.status == NUMERICAL_FAILURE:
            self.unresolved.append(tuple(self.combos[k].tolist()))
        if r.status != OPTIMAL:
            self.alive[k] = False
            return None
        self.lower[k] = self.value[k] = r.value
        return r

    def first_incumbent(self):
        """Steps 2-3: the first feasible combination of the LIST gives the first incumbent; returns its
        worst vertex ``j_hat`` (None: no combination is feasible)."""
        C, l = self.C, len(self.V)
        for k in range(C):
            self.progress(lambda: f"looking for a first feasible combination: {k}/{C}", self.state)
            r = self.run_exact(k, range(l), np.inf)
            if r is not None:
                self.incumbent = r.value
                return r.worst
        return None

    def bound_at_vertex(self, j_hat: int) -> np.ndarray:
        """Step 4: the bounding LP at vertex ``j_hat`` for every combination in the LIST (not solved
        again for a pair already bounded); eliminates those above the incumbent. Returns the LP's
        values at ``j_hat`` per combination."""
        c, alive, lower, tol, progress = self.counters, self.alive, self.lower, self.tol, self.progress
        rel = self.relaxed.setdefault(j_hat, np.full(self.C, np.nan))
        todo = np.flatnonzero(alive & np.isnan(rel))
        w = self.V[j_hat]
        for count, k in enumerate(todo):
            s = self.bound_lp.solve(self.combos[k], w)
            c["lp"] += 1
            if s.status == INFEASIBLE:
                rel[k] = np.inf
                alive[k] = False
                c["eliminated_by_lp"] += 1
            elif s.status == NUMERICAL_FAILURE:
                rel[k] = 0.0  # no information; keep the combination
                c["lp_failures"] += 1
            else:
                rel[k] = s.value
                if s.value > lower[k]:
                    lower[k] = s.value
                if not within(lower[k], self.incumbent, tol):
                    alive[k] = False
                    c["eliminated_by_lp"] += 1
            progress(lambda: f"pass {c['passes']}: LP {count + 1}/{len(todo)} at vertex {j_hat}, "
                             f"incumbent {self.incumbent * progress.value_scale:.6g}, {int(alive.sum())} alive",
                     self.state)
        return rel

    def solve_least_bound(self, rel: np.ndarray, j_hat: int) -> int:
        """Steps 5-6: Subproblem 1 at the unsolved combination of the LIST with the least bound
        ``rel`` (back to step 5 while it is eliminated), starting at vertex ``j_hat``; returns the next
        ``j_hat`` (its worst vertex; unchanged when none is left)."""
        l, tol, progress = len(self.V), self.tol, self.progress
        while True:
            progress(lambda: f"pass {self.counters['passes']}: Subproblem 1, "
                             f"incumbent {self.incumbent * progress.value_scale:.6g}", self.state)
            cand = np.flatnonzero(self.alive & ~self.solved)
            if len(cand) == 0:
                return j_hat
            k_hat = cand[np.argmin(rel[cand])]
            order = [j_hat] + [j for j in range(l) if j != j_hat]
            r = self.run_exact(k_hat, order, self.incumbent * (1 + tol))
            if r is None:
                continue  # eliminated: back to step 5
            self.incumbent = min(self.incumbent, r.value)
            return r.worst

    def all_within_tolerance(self) -> bool:
        """Step 7: drop the combinations bounded above the incumbent; True (stop) when every bound left
        in the LIST is within ``tol`` of the incumbent."""
        inc, tol = self.incumbent, self.tol
        self.alive &= self.lower <= inc + margin(inc, tol)
        left = self.alive & ~self.solved
        return not left.any() or self.lower[left].min() >= inc - margin(inc, tol)

    def solve_ties(self) -> list:
        """After step 7: the combinations left within ``tol`` are solved exactly; returns those tied
        with the optimum."""
        l, tol, progress = len(self.V), self.tol, self.progress
        for k in np.flatnonzero(self.alive & ~self.solved):
            progress(lambda: f"solving the combinations tied with {self.incumbent * progress.value_scale:.6g}",
                     self.state)
            r = self.run_exact(k, range(l), self.incumbent * (1 + tol))
            if r is not None:
                self.incumbent = min(self.incumbent, r.value)
        inc = self.incumbent
        keep = self.alive & self.solved & (self.value <= inc + margin(inc, tol))
        return [tuple(self.combos[k].tolist()) for k in np.flatnonzero(keep)]

    def stopped(self, e: SearchStopped, proves_bounds: bool) -> MethodOutcome:
        """The anytime outcome of a run stopped by ``e``: combinations never bounded count 0; those still
        in the LIST count their best bound (always 0 when the bounding LP is no lower bound)."""
        inc = self.incumbent
        left = self.alive & ~self.solved
        if not proves_bounds:
            lb = 0.0
        else:
            lb = min(inc, float(self.lower[left].min())) if left.any() else inc
        keep = self.solved & (self.value <= inc + margin(inc, self.tol))
        return MethodOutcome(inc, [tuple(self.combos[k].tolist()) for k in np.flatnonzero(keep)], self.unresolved,
                             self.counters, time.perf_counter() - self.t0, e.status, str(e), lb)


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
