"""The MISOCP of scripts/bench_misocp.py, an independent formulation of REFS eq. (5) (binaries,
every candidate's forces at every vertex, big-M), solved by SCIP: its optimum is rexfs's certified
rho and its contacts rexfs's, whatever sound big-M it is given (the bench checks the linearized form
against the ``modified`` search on every instance)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import bench_misocp  # noqa: E402
from rexfs import solve  # noqa: E402


@pytest.fixture(scope="module")
def tiny():
    problem = bench_misocp.tiny_problem()
    return problem, solve(problem, "fast")


def test_soc_misocp_optimum_is_the_certified_rho(tiny):
    problem, res = tiny
    assert (problem.candidates.n, len(problem.wrench_set.vertices), problem.fingers) == (10, 4, 3)
    # any M >= rho* is a sound big-M: a loose one, so that the answer owes nothing to it
    model = bench_misocp.misocp(problem, "soc", big_m=3.0 * res.rho)
    out = bench_misocp.solve_scip(model, time_limit=60)
    assert out.status == "optimal"
    assert out.value == pytest.approx(res.rho, rel=1e-5) and out.bound == pytest.approx(res.rho, rel=1e-5)
    assert out.contacts == res.contacts


def test_a_big_m_below_the_optimum_cuts_it_off(tiny):
    problem, res = tiny
    out = bench_misocp.solve_scip(bench_misocp.misocp(problem, "soc", big_m=0.9 * res.rho), time_limit=60)
    assert out.status == "infeasible"
