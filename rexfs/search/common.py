"""Pieces every search shares: evaluating one combination and breaking ties.

Ties: combinations whose rho is within ``tol`` (relative) of the optimum are equally optimal; among
them the one with the smallest total-force criterion ``max_w min sqrt(sum_i |f_i|^2)`` (REFS
section IV-A) wins, then the lexicographically smallest index tuple.
"""

from __future__ import annotations

import numpy as np

from ..problem.grasp_problem import GraspProblem
from .result import GraspEvaluation
from ..problem.scaling import UnitScaling
from ..solvers.status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL
from .subproblems import Subproblem2, subproblem1
from .arguments import check_contacts

DEFAULT_TOL = 1e-6


def margin(best: float, tol: float) -> float:
    """The absolute tolerance ``tol * |best|`` (floored) within which values count as equal."""
    return tol * max(abs(best), 1e-12)


def within(value: float, best: float, tol: float) -> bool:
    return value <= best + margin(best, tol)


def evaluate(problem: GraspProblem, contacts, *, total: bool = True) -> GraspEvaluation:
    """Subproblem 1 (eq. 7) at one combination (``contacts``: m candidate indices), every vertex
    solved, forces kept; solved in the unit scaling of :mod:`rexfs.problem.scaling` and reported in
    the problem's own units (rho and forces in N by convention; forces are the fingers' on the object).
    ``total``: also the total-force criterion of section IV-A."""
    check_contacts(problem, contacts)
    scaling = UnitScaling.of(problem)
    return scaling.evaluation(evaluate_scaled(scaling.problem(problem), contacts, total=total))


def evaluate_scaled(problem: GraspProblem, contacts, *, total: bool = True) -> GraspEvaluation:
    """:func:`evaluate` on a problem already in internal units (the searches' own problem)."""
    idx = np.asarray(sorted(int(c) for c in contacts))
    if len(idx) != problem.fingers:
        raise ValueError(f"expected {problem.fingers} contacts, got {len(idx)}")
    if len(set(idx.tolist())) != len(idx) or idx.min() < 0 or idx.max() >= problem.candidates.n:
        raise ValueError(f"contacts must be distinct indices in [0, {problem.candidates.n})")
    sp2 = Subproblem2(problem.data, problem.fingers)
    V = problem.wrench_set.vertices
    l, m, d = len(V), len(idx), problem.dim
    per = np.full(l, np.nan)
    forces = np.full((l, m, d), np.nan)
    duals = np.full((l, problem.data.D), np.nan)
    torsions = np.full((l, m), np.nan) if problem.contact.torsion else None
    status = OPTIMAL
    for j in range(l):
        s = sp2.solve(idx, V[j])
        per[j] = s.value
        if s.status == OPTIMAL:
            forces[j] = sp2.world_forces(idx, s.variables)
            duals[j] = s.dual
            if torsions is not None:
                torsions[j] = s.variables[:, -1]
        elif status == OPTIMAL or s.status == NUMERICAL_FAILURE:
            status = s.status
    worst = int(np.nanargmax(np.where(np.isinf(per), np.nan, per))) if np.isfinite(per).any() else -1
    if status == INFEASIBLE:
        worst = int(np.argmax(np.isinf(per)))
    rho = float(per[worst]) if status == OPTIMAL else None
    tf = None
    if total and status == OPTIMAL:
        st = Subproblem2(problem.data, problem.fingers, "total")
        r = subproblem1(st, idx, V)
        tf = r.value if r.status == OPTIMAL else None
    return GraspEvaluation(status, tuple(int(i) for i in idx), rho, per, worst, forces, torsions, duals, tf,
                           socp=l + (l if tf is not None else 0))


def tie_order(entries, tol: float) -> list:
    """``(value, combo)`` pairs in the documented ranking order: groups of values within ``tol`` of
    the group's lowest value, lowest group first, each group by index tuple (so the order never
    depends on solver noise, search order or worker count)."""
    items = sorted((float(v), tuple(int(i) for i in c)) for v, c in entries)
    out, i = [], 0
    while i < len(items):
        j = i
        while j < len(items) and within(items[j][0], items[i][0], tol):
            j += 1
        out += sorted(items[i:j], key=lambda e: e[1])
        i = j
    return out


def break_ties(problem: GraspProblem, ties, tol: float, counters: dict) -> tuple:
    """Pick among equally optimal combinations by the total-force criterion (section IV-A)."""
    ties = sorted(tuple(int(c) for c in t) for t in ties)
    if len(ties) == 1:
        return ties[0]
    st = Subproblem2(problem.data, problem.fingers, "total")
    V = problem.wrench_set.vertices
    best, best_val = ties[0], np.inf
    for t in ties:
        bound = best_val * (1 + tol) if np.isfinite(best_val) else np.inf
        r = subproblem1(st, np.asarray(t), V, bound=bound)
        counters["socp_tie_break"] = counters.get("socp_tie_break", 0) + r.solves
        if r.status == OPTIMAL and r.value < best_val * (1 - tol):
            best, best_val = t, r.value
    return best
