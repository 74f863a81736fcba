"""The HiGHS adapter: statuses and the interior-point retry."""

import numpy as np

from rexfs.solvers.highs_lp import solve_lp
from rexfs.solvers.status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL


def _lp(rhs):
    """min x + y  s.t.  x + y = rhs, x, y in [0, 1]."""
    return np.ones(2), None, None, np.ones((1, 2)), np.array([rhs]), [(0, 1), (0, 1)]


def test_statuses():
    sol = solve_lp(*_lp(1.5))
    assert sol.status == OPTIMAL and np.isclose(sol.value, 1.5) and np.isclose(sol.x.sum(), 1.5)
    sol = solve_lp(*_lp(3.0))
    assert sol.status == INFEASIBLE and sol.value == np.inf and sol.x is None


def test_retry_with_the_interior_point_method(monkeypatch):
    import scipy.optimize

    methods = []
    real = scipy.optimize.linprog

    def flaky(*args, method, **kwargs):
        methods.append(method)
        res = real(*args, method=method, **kwargs)
        if method == "highs":
            res.status = 4  # numerical difficulties
        return res

    monkeypatch.setattr(scipy.optimize, "linprog", flaky)
    sol = solve_lp(*_lp(1.5))
    assert methods == ["highs", "highs-ipm"] and sol.status == OPTIMAL and np.isclose(sol.value, 1.5)
    methods.clear()
    monkeypatch.setattr(scipy.optimize, "linprog", lambda *a, method, **k: methods.append(method) or
                        type("Res", (), {"status": 4, "message": "numerical difficulties"})())
    sol = solve_lp(*_lp(1.5))
    assert methods == ["highs", "highs-ipm"] and sol.status == NUMERICAL_FAILURE and np.isnan(sol.value)
