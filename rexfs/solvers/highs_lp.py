"""HiGHS adapter (through ``scipy.optimize.linprog``) for the REFS paper's linear programs; the only
module that calls linprog.

Statuses: linprog status 0 -> optimal, 2 -> infeasible; anything else (iteration limit, numerical
trouble, unbounded -- impossible for our bounded-below objectives) is retried once with HiGHS's
interior-point method (``highs-ipm``; the first attempt, ``highs``, lets HiGHS choose)
and then reported as ``numerical_failure``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL


@dataclass
class LpSolution:
    status: str
    value: float
    x: np.ndarray | None
    message: str


def solve_lp(c, A_ub, b_ub, A_eq, b_eq, bounds) -> LpSolution:
    """``min c'x  s.t.  A_ub x <= b_ub, A_eq x = b_eq, bounds``."""
    from scipy.optimize import linprog  # here: scipy.optimize is slow to import and most runs never need it

    for method in ("highs", "highs-ipm"):
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method=method)
        if res.status == 0:
            return LpSolution(OPTIMAL, float(res.fun), res.x, res.message)
        if res.status == 2:
            return LpSolution(INFEASIBLE, np.inf, None, res.message)
    return LpSolution(NUMERICAL_FAILURE, np.nan, None, res.message)
