"""HiGHS adapter (through ``scipy.optimize.linprog``) for the REFS paper's linear programs; the only
module that calls linprog. Registered as the LP backend ``"highs"`` (:data:`rexfs.solvers.LP_BACKENDS`):
callers solve an :class:`~rexfs.solvers.lp.LPProblem` through :func:`rexfs.solvers.solve_lp`.

Statuses: linprog status 0 -> optimal, 2 -> infeasible; anything else (iteration limit, numerical
trouble, unbounded -- impossible for our bounded-below objectives) is retried once with HiGHS's
interior-point method (``highs-ipm``; the first attempt, ``highs``, lets HiGHS choose)
and then reported as ``numerical_failure``.
"""

from __future__ import annotations

import numpy as np

from .lp import LPProblem, LPSolution
from .status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL

__all__ = ["solve", "solve_lp", "LpSolution"]

LpSolution = LPSolution  # the name this module's solutions had


def solve(problem: LPProblem) -> LPSolution:
    """Solve ``problem`` with HiGHS (the module docstring's statuses and retry)."""
    from scipy.optimize import linprog  # here: scipy.optimize is slow to import and most runs never need it

    p = problem
    for method in ("highs", "highs-ipm"):
        res = linprog(p.c, A_ub=p.A_ub, b_ub=p.b_ub, A_eq=p.A_eq, b_eq=p.b_eq, bounds=p.bounds, method=method)
        if res.status == 0:
            return LPSolution(OPTIMAL, float(res.fun), res.x, res.message)
        if res.status == 2:
            return LPSolution(INFEASIBLE, np.inf, None, res.message)
    return LPSolution(NUMERICAL_FAILURE, np.nan, None, res.message)


def solve_lp(c, A_ub, b_ub, A_eq, b_eq, bounds) -> LPSolution:
    """``min c'x  s.t.  A_ub x <= b_ub, A_eq x = b_eq, bounds`` (:func:`solve` of that :class:`LPProblem`)."""
    return solve(LPProblem(c, A_ub, b_ub, A_eq, b_eq, bounds))
