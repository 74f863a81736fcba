"""LP and QP backends behind the same seam as the conic ones: a neutral problem and solution type per
kind, a registry of adapters, and callers that reach a backend only through ``rexfs.solvers``."""

from __future__ import annotations

import ast
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import rexfs.solvers as solvers
from rexfs.control.force_qp import ForceController, Grasp, forces
from rexfs.robots.squeeze import grip_force
from rexfs.search.subproblems import RelaxedLP
from rexfs.solvers import LPProblem, LPSolution, QPProblem, QPSolution
from rexfs.solvers.status import INFEASIBLE, OPTIMAL

PKG = Path(__file__).resolve().parents[2] / "rexfs"
ADAPTERS = {f"rexfs.solvers.{m}" for m in (*solvers.CONIC_BACKENDS.values(), *solvers.LP_BACKENDS.values(),
                                           *solvers.QP_BACKENDS.values())}


def _lp(rhs):
    """min x + y  s.t.  x + y = rhs, x, y in [0, 1]."""
    return LPProblem(np.ones(2), A_eq=np.ones((1, 2)), b_eq=np.array([rhs]), bounds=[(0, 1), (0, 1)])


def test_the_package_solves_the_neutral_types():
    sol = solvers.solve_lp(_lp(1.5))
    assert isinstance(sol, LPSolution) and sol.status == OPTIMAL and np.isclose(sol.value, 1.5)
    assert solvers.solve_lp(_lp(3.0)).status == INFEASIBLE
    qp = QPProblem(np.eye(2), np.ones((1, 2)), np.array([1.0]), -np.eye(2))  # min |x|^2 / 2, x0 + x1 = 1, x >= 0
    sol = solvers.solve_qp(qp)
    assert isinstance(sol, QPSolution) and sol.status == OPTIMAL and np.allclose(sol.x, 0.5, atol=1e-6)
    assert solvers.solve_qp(qp, solver="clarabel").status == OPTIMAL
    with pytest.raises(ValueError, match="registered: highs"):
        solvers.solve_lp(_lp(1.5), backend="nosuch")
    with pytest.raises(ValueError, match="registered: qpsolvers"):
        solvers.solve_qp(qp, backend="nosuch")


@pytest.fixture
def toy_backends(monkeypatch):
    """A toy LP and a toy QP backend registered in place of the defaults; each records its calls and
    hands the problem to the real adapter."""
    calls = []
    real_lp = solvers.lp_backend("highs")
    lp = types.ModuleType("rexfs.solvers.toy_lp")
    lp.solve = lambda problem: calls.append(("lp", type(problem).__name__)) or real_lp.solve(problem)
    real_qp = solvers.qp_backend("qpsolvers")
    qp = types.ModuleType("rexfs.solvers.toy_qp")
    qp.solve = lambda problem, **k: calls.append(("qp", type(problem).__name__)) or real_qp.solve(problem, **k)
    qp.Template = lambda *a, **k: calls.append(("qp template", None)) or real_qp.Template(*a, **k)
    qp.installed, qp.check_solver = real_qp.installed, real_qp.check_solver
    monkeypatch.setitem(sys.modules, "rexfs.solvers.toy_lp", lp)
    monkeypatch.setitem(sys.modules, "rexfs.solvers.toy_qp", qp)
    monkeypatch.setitem(solvers.LP_BACKENDS, solvers.DEFAULT_LP, "toy_lp")
    monkeypatch.setitem(solvers.QP_BACKENDS, solvers.DEFAULT_QP_BACKEND, "toy_qp")
    return calls


def test_callers_reach_a_registered_backend_through_the_registry(toy_backends, rng):
    from helpers import make_problem

    p = make_problem(rng, 8, 3, 3)
    assert RelaxedLP(p.data, 3).solve([0, 1, 2], p.wrench_set.vertices[0]).status in (OPTIMAL, INFEASIBLE)
    assert toy_backends == [("lp", "LPProblem")]  # the search's relaxed problem
    toy_backends.clear()
    f, t = grip_force([[1.0, 0, 0], [-1.0, 0, 0]], [[1.0, 0, 0], [-1.0, 0, 0]], 0.5, 10.0)
    assert toy_backends == [("lp", "LPProblem")] and t == pytest.approx(10.0, rel=1e-6)  # the squeeze's grip
    toy_backends.clear()
    g = Grasp.from_arrays([[1.0, 0, 0], [-1.0, 0, 0]], [[1.0, 0, 0], [-1.0, 0, 0]], 0.8)
    assert forces(g, [0, 0, -1.0, 0, 0, 0]).status == OPTIMAL
    assert toy_backends == [("qp", "QPProblem")]  # the forces' one-shot QP
    toy_backends.clear()
    ctl = ForceController(g)
    assert ctl.solve([0, 0, 0, 1.0, 0, 0]).status == INFEASIBLE  # a moment about the fingers' line: HiGHS proves it
    assert toy_backends[0] == ("qp template", None) and ("lp", "LPProblem") in toy_backends


def _imported(path: Path) -> set[str]:
    """Every ``rexfs`` module name ``path`` imports (absolute or relative, at any depth), as written."""
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    package = parts[:-1] if parts[-1] != "__init__" else parts[:-1]
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = ".".join(package[: len(package) - node.level + 1] + ([node.module] if node.module else [])) \
                if node.level else node.module or ""
            names |= {base} | {f"{base}.{a.name}" for a in node.names}
    return names


def test_no_module_outside_the_solvers_imports_an_adapter():
    users = {str(p.relative_to(PKG)): sorted(u) for p in sorted(PKG.rglob("*.py"))
             if "solvers" not in p.relative_to(PKG).parts[:1] and (u := _imported(p) & ADAPTERS)}
    assert not users, f"solver adapters imported outside rexfs/solvers/ (use rexfs.solvers): {users}"
    assert {"rexfs.solvers.highs_lp", "rexfs.solvers.qp", "rexfs.solvers.clarabel_conic"} <= ADAPTERS
    # the check sees both spellings
    probe = PKG / "search" / "subproblems.py"
    assert "rexfs.solvers.conic" in _imported(probe) and "rexfs.solvers" in _imported(probe)
