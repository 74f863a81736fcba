"""The conic backend registry: callers reach a backend only through rexfs.solvers."""

import sys
import types

import numpy as np
import pytest

import rexfs.solvers as solvers
from rexfs.solvers.conic import ConicProblem, Nonnegative, SecondOrder
from rexfs.solvers.status import OPTIMAL


def _socp():
    # min -x0  s.t.  ||x|| <= 1 (as s = (1, x) in SOC), x0 >= -1
    A = np.vstack([np.zeros((1, 2)), -np.eye(2), [[-1.0, 0.0]]])
    b = np.array([1.0, 0.0, 0.0, 1.0])
    return ConicProblem(np.array([-1.0, 0.0]), A, b, (SecondOrder(3), Nonnegative(1)))


def test_default_backend_solves_through_the_registry():
    sol = solvers.solve_conic(_socp())
    assert sol.status == OPTIMAL and sol.x[0] == pytest.approx(1.0, abs=1e-6)


def test_unknown_backend_names_the_registered_ones():
    with pytest.raises(ValueError, match="registered: clarabel"):
        solvers.solve_conic(_socp(), backend="nosuch")


def test_a_registered_backend_is_what_callers_get(monkeypatch):
    """One module plus one registry line: every caller of solve_conic / conic_template uses it."""
    calls = []
    fake = types.ModuleType("rexfs.solvers.fake_conic")

    def solve(problem, **options):
        calls.append(("solve", options))
        return solvers.conic_backend("clarabel").solve(problem, **options)

    fake.solve = solve
    fake.Template = lambda *a, **k: calls.append(("template", k)) or solvers.conic_backend("clarabel").Template(*a, **k)
    monkeypatch.setitem(sys.modules, "rexfs.solvers.fake_conic", fake)
    monkeypatch.setitem(solvers.CONIC_BACKENDS, "fake", "fake_conic")
    assert solvers.solve_conic(_socp(), backend="fake", settings={"max_iter": 50}).status == OPTIMAL
    assert calls == [("solve", {"settings": {"max_iter": 50}})]
