"""The clarabel adapter: one status map, retries, neutral cones against clarabel's own, the template."""

import pickle

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp

from rexfs.solvers import clarabel_conic
from rexfs.solvers.clarabel_conic import ClarabelTemplate, solve
from rexfs.solvers.conic import ConicProblem, Nonnegative, PSDTriangle, SecondOrder, Zero, svec
from rexfs.solvers.status import INEXACT, INEXACT_INFEASIBLE, INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL


def _lp(lower=1.0):
    """min x  s.t.  x >= lower (one nonnegative row: -x + s = -lower)."""
    return ConicProblem(np.array([1.0]), sp.csc_matrix([[-1.0]]), np.array([-lower]), [Nonnegative(1)])


class _Scripted:
    """Stands in for ``clarabel.DefaultSolver``: answers the scripted raw statuses in turn and
    records the settings of every solver built."""

    def __init__(self, statuses):
        self.statuses, self.settings = list(statuses), []

    def __call__(self, P, q, A, b, cones, settings):
        self.settings.append(settings)
        script = self

        class Solver:
            def solve(self):
                raw = script.statuses.pop(0) if len(script.statuses) > 1 else script.statuses[0]
                return type("Sol", (), dict(status=raw, x=[1.0], s=[0.0], z=[1.0], obj_val=1.0, iterations=3,
                                            solve_time=1e-4))()

        return Solver()


@pytest.mark.parametrize("raw, status", [("Solved", OPTIMAL), ("PrimalInfeasible", INFEASIBLE),
                                         ("AlmostSolved", INEXACT), ("AlmostPrimalInfeasible", INEXACT_INFEASIBLE),
                                         ("MaxIterations", NUMERICAL_FAILURE), ("NumericalError", NUMERICAL_FAILURE),
                                         ("InsufficientProgress", NUMERICAL_FAILURE)])
def test_status_translation(monkeypatch, raw, status):
    fake = _Scripted([raw])
    monkeypatch.setattr(clarabel_conic.clarabel, "DefaultSolver", fake)
    sol = solve(_lp())
    assert sol.status == status and sol.raw_status == raw
    solved = status in (OPTIMAL, INFEASIBLE)
    assert len(fake.settings) == (1 if solved else 3) and sol.retried == (not solved)  # two retries
    assert sol.exact_status == (status if solved else NUMERICAL_FAILURE)
    expected = {OPTIMAL: 1.0, INEXACT: 1.0, INFEASIBLE: np.inf}.get(status, np.nan)
    assert sol.value == expected or np.isnan(sol.value) and np.isnan(expected)


def test_inexact_accepted_ends_the_retries(monkeypatch):
    fake = _Scripted(["AlmostSolved"])
    monkeypatch.setattr(clarabel_conic.clarabel, "DefaultSolver", fake)
    sol = solve(_lp(), accept_inexact=True)
    assert sol.status == INEXACT and not sol.retried and len(fake.settings) == 1


def test_retries_use_the_documented_settings(monkeypatch):
    fake = _Scripted(["NumericalError", "MaxIterations", "Solved"])
    monkeypatch.setattr(clarabel_conic.clarabel, "DefaultSolver", fake)
    sol = solve(_lp(), settings={"tol_feas": 1e-7})
    assert sol.status == OPTIMAL and sol.retried
    first, second, third = fake.settings
    assert all(s.tol_feas == 1e-7 and not s.verbose for s in fake.settings)  # the caller's overrides stay
    assert first.equilibrate_enable and first.max_iter == clarabel.DefaultSettings().max_iter
    assert not second.equilibrate_enable and second.max_iter == 500
    assert third.equilibrate_enable and third.max_iter == 500


def test_a_real_retry_solves_what_the_first_settings_cannot():
    sol = solve(_lp(), settings={"max_iter": 1})
    assert sol.retried and sol.status == OPTIMAL and np.isclose(sol.x[0], 1.0, atol=1e-7)
    t = ClarabelTemplate([1.0], [0], [0], [-1.0], (1, 1), [-1.0], [Nonnegative(1)], settings={"max_iter": 1})
    sol = t.solve()
    assert sol.retried and sol.status == OPTIMAL and np.isclose(sol.x[0], 1.0, atol=1e-7)


def test_infeasible_keeps_the_farkas_ray():
    # x >= 1 and x <= 0
    p = ConicProblem(np.array([0.0]), sp.csc_matrix([[-1.0], [1.0]]), np.array([-1.0, 0.0]), [Nonnegative(2)])
    sol = solve(p)
    assert sol.status == INFEASIBLE and sol.value == np.inf
    z = sol.z / np.abs(sol.z).sum()
    assert np.all(z >= -1e-9) and abs(p.A.T @ z).max() < 1e-8 and p.b @ z < 0


def test_problem_checks_its_shapes_and_cones():
    with pytest.raises(ValueError, match="cones need 2 rows"):
        ConicProblem(np.zeros(1), np.ones((1, 1)), np.zeros(1), [Nonnegative(2)])
    with pytest.raises(ValueError, match="no cone"):
        solve(ConicProblem(np.zeros(1), np.ones((1, 1)), np.zeros(1), [type("Other", (), {"rows": 1})()]))


def _socp():
    """min t  s.t.  ||x - c|| <= t, x1 + x2 = 1, x >= 0 (x in R^2): SOC, zero and nonnegative rows."""
    c = np.array([2.0, -1.0])
    # variables (t, x1, x2); rows: zero (x1 + x2 = 1), nonneg (x >= 0), SOC (t, x - c)
    A = np.array([[0, 1, 1], [0, -1, 0], [0, 0, -1], [-1, 0, 0], [0, -1, 0], [0, 0, -1]], float)
    b = np.array([1, 0, 0, 0, -c[0], -c[1]])
    return np.array([1.0, 0, 0]), A, b


def _direct(q, A, b, cones, P=None):
    s = clarabel.DefaultSettings()
    s.verbose = False
    P = sp.csc_matrix((len(q), len(q))) if P is None else P
    sol = clarabel.DefaultSolver(P, q, sp.csc_matrix(A), b, cones, s).solve()
    assert str(sol.status) == "Solved"
    return np.asarray(sol.x), float(sol.obj_val)


def test_neutral_cones_give_clarabels_answer_socp():
    q, A, b = _socp()
    sol = solve(ConicProblem(q, A, b, [Zero(1), Nonnegative(2), SecondOrder(3)]))
    x, val = _direct(q, A, b, [clarabel.ZeroConeT(1), clarabel.NonnegativeConeT(2), clarabel.SecondOrderConeT(3)])
    assert sol.status == OPTIMAL
    assert np.allclose(sol.x, x, atol=1e-12) and sol.value == pytest.approx(val, rel=1e-12)
    assert sol.x[1:] == pytest.approx([1.0, 0.0], abs=1e-7) and sol.value == pytest.approx(np.sqrt(2), rel=1e-7)


def test_neutral_cones_give_clarabels_answer_sdp():
    """min <C, X>  s.t.  trace X = 1, X PSD: the smallest eigenvalue of C."""
    rng = np.random.default_rng(3)
    B = rng.normal(size=(3, 3))
    C = B + B.T
    n, d = 3, 6
    A = sp.vstack([sp.csc_matrix(svec(np.eye(n))[None, :]), -sp.identity(d)]).tocsc()
    b = np.concatenate([[1.0], np.zeros(d)])
    sol = solve(ConicProblem(svec(C), A, b, [Zero(1), PSDTriangle(n)]))
    x, val = _direct(svec(C), A, b, [clarabel.ZeroConeT(1), clarabel.PSDTriangleConeT(n)])
    assert sol.status == OPTIMAL
    assert np.allclose(sol.x, x, atol=1e-12) and sol.value == pytest.approx(val, rel=1e-12)
    assert sol.value == pytest.approx(np.linalg.eigvalsh(C)[0], abs=1e-7)


def _template_problem():
    q, A, b = _socp()
    rows, cols = np.nonzero(np.ones_like(A))  # every entry, explicit zeros included
    order = np.random.default_rng(0).permutation(len(rows))  # entries in any order
    return q, A, b, rows[order], cols[order]


def test_template_re_solve_matches_a_fresh_solve_after_updates():
    q, A, b, rows, cols = _template_problem()
    cones = [Zero(1), Nonnegative(2), SecondOrder(3)]
    t = ClarabelTemplate(q, rows, cols, A[rows, cols], A.shape, b, cones)
    assert t.solve().value == pytest.approx(solve(ConicProblem(q, A, b, cones)).value, rel=1e-9)
    rng = np.random.default_rng(1)
    for _ in range(3):
        A2 = A.copy()
        A2[0, 1:] = rng.uniform(0.5, 2.0, 2)  # new balance coefficients
        b2 = b.copy()
        b2[4:] = rng.normal(size=2)  # new centre
        q2 = np.array([1.0, *rng.uniform(0.0, 0.1, 2)])  # new cost
        t.update(A=A2[rows, cols], b=b2, q=q2)
        got, ref = t.solve(), solve(ConicProblem(q2, A2, b2, cones), settings=clarabel_conic.TEMPLATE_SETTINGS)
        assert got.status == ref.status == OPTIMAL and not got.retried
        # x is pinned only to about the square root of the tolerances on this round optimum
        assert got.value == pytest.approx(ref.value, rel=1e-7) and np.allclose(got.x, ref.x, atol=1e-3)
        assert got.z[0] == pytest.approx(ref.z[0], rel=1e-5)  # the balance row's multiplier
    clone = pickle.loads(pickle.dumps(t))  # the search's worker processes get templates this way
    assert clone._solver is None and clone.solve().value == pytest.approx(t.solve().value, rel=1e-7)


def test_template_solver_is_built_once_and_rebuilt_after_a_retry(monkeypatch):
    q, A, b, rows, cols = _template_problem()
    t = ClarabelTemplate(q, rows, cols, A[rows, cols], A.shape, b, [Zero(1), Nonnegative(2), SecondOrder(3)])
    built = []
    real = clarabel_conic.clarabel.DefaultSolver
    monkeypatch.setattr(clarabel_conic.clarabel, "DefaultSolver", lambda *a: built.append(1) or real(*a))
    for k in range(4):
        t.update(b=b + 0.1 * k)
        assert t.solve().status == OPTIMAL
    assert len(built) == 1  # updated in place
    stalled = _Scripted(["NumericalError"])(None, None, None, None, None, None)
    stalled.update = lambda **data: None
    t._solver = stalled  # an updated solver that stalls: the retry builds a fresh one
    sol = t.solve()
    assert sol.retried and sol.status == OPTIMAL and len(built) == 2
    assert t._solver is None  # rebuilt on the next solve
    assert t.solve().status == OPTIMAL and len(built) == 3
