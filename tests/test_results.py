"""The result protocol (:mod:`rexfs.result`), the status vocabulary (:mod:`rexfs.status`) and the search
methods registry (:mod:`rexfs.search.methods`): every job kind's ``result.json`` is its result's
``to_dict()``, every status any job writes is a word of the vocabulary, and a method's capabilities
decide what ``solve`` lets it do."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rexfs import status
from rexfs.config.search import read_toml
from rexfs.errors import InputError
from rexfs.jobs import job_of
from rexfs.result import UNITS, Result
from rexfs.search import METHODS, Method, solve
from rexfs.search import exhaustive
from rexfs.status import VOCABULARY, aggregate, exit_code

from helpers import make_problem, write_square

ROOT = Path(__file__).resolve().parents[1]


def _far_grasp(tmp_path: Path) -> Path:
    """The cylinder grasp out of the arm's reach, the best combination, one attempt: status unreachable."""
    text = (ROOT / "configs/robot/cylinder_grasp.toml").read_text()
    text = text.replace("object_position = [0.55, 0.0, 0.08]", "object_position = [1.6, 0.0, 0.08]")
    text = text.replace("top = 10 ", "top = 1 ").replace("hand_attempts = 3", "hand_attempts = 1\nrestarts = 1")
    path = tmp_path / "far.toml"
    path.write_text(text)
    return path


CONFIGS = {
    "search": lambda tmp: write_square(tmp),
    "closure": lambda tmp: ROOT / "configs/closure/sphere_1_infeasible.toml",
    "reach": lambda tmp: ROOT / "configs/robot/reach_one.toml",
    "grasp": _far_grasp,
}
EXPECTED = {"search": status.OPTIMAL, "closure": status.INFEASIBLE, "reach": status.REACHABLE,
            "grasp": status.UNREACHABLE}


def _statuses(doc) -> list[str]:
    """Every value of a ``status`` or ``outcome`` key (and the grasp tries' ``hand`` / ``arm``) anywhere in ``doc``."""
    found = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            if k in ("status", "outcome", "hand", "arm") and isinstance(v, str):
                found.append(v)
            else:
                found += _statuses(v)
    elif isinstance(doc, list):
        for v in doc:
            found += _statuses(v)
    return found


@pytest.mark.parametrize("kind", sorted(CONFIGS))
def test_result_json_is_to_dict_and_speaks_the_vocabulary(kind, tmp_path):
    path = CONFIGS[kind](tmp_path)
    doc = read_toml(path)
    job = job_of(doc, str(path))
    spec = job.parse(doc, str(path), path.parent)
    run = {"run_id": "0123456789ab", "fields": {"a.b": 1}}
    res = job.run(spec, tmp_path / "out", progress=False, extra=run)
    assert isinstance(res, Result)
    written = json.loads((tmp_path / "out" / "result.json").read_text())
    assert written == json.loads(json.dumps(res.to_dict(), allow_nan=False))  # nothing added after
    assert written["job"] == kind and written["run_id"] == run["run_id"] and written["fields"] == run["fields"]
    assert res.status == written["status"] == EXPECTED[kind]
    assert written["message"] == res.message and written["timings"]["wall"] > 0
    assert isinstance(res.counters, dict) and written["counters"] == json.loads(json.dumps(res.counters))
    found = _statuses(written)
    assert found and set(found) <= VOCABULARY, set(found) - VOCABULARY
    assert written["units"] == UNITS and written["units"]["force"] == "N"
    env = written["environment"]
    assert env["rexfs"] == written["rexfs_version"] and {"python", "numpy", "scipy", "clarabel", "git_commit"} <= set(env)
    assert all(isinstance(env[k], str) for k in ("python", "numpy", "scipy", "clarabel"))
    line = repr(res)  # one short line, not the arrays
    assert len(line) < 200 and "\n" not in line and repr(res.status) in line and res.name in line, line


def test_reach_aggregate_status():
    R, U, N = status.REACHABLE, status.UNREACHABLE, status.NUMERICAL_FAILURE
    assert aggregate([R, R]) == R and aggregate([U]) == U and aggregate([N, N]) == N
    assert aggregate([R, U, R]) == aggregate([R, N]) == status.PARTIAL
    assert aggregate([]) == status.UNKNOWN


def test_exit_codes_by_status():
    assert {s: exit_code(s) for s in (status.NUMERICAL_FAILURE, status.TIMEOUT, status.INTERRUPTED)} == \
        {status.NUMERICAL_FAILURE: 3, status.TIMEOUT: 4, status.INTERRUPTED: 130}
    answers = VOCABULARY - {status.NUMERICAL_FAILURE, status.TIMEOUT, status.INTERRUPTED}
    assert {exit_code(s) for s in answers} == {0}


def test_a_method_without_ranking_is_refused_top_above_one(rng, monkeypatch):
    """A toy method registered with ranking=False runs at top = 1 (the exhaustive optimum) and is
    refused top = 2 with a message naming the methods that rank."""
    monkeypatch.setitem(METHODS, "toy", Method("toy", exhaustive.search))
    problem = make_problem(rng, 7, 2, 2)
    res = solve(problem, "toy")
    ref = solve(problem, "exhaustive")
    assert res.method == "toy" and res.status == ref.status and res.rho == pytest.approx(ref.rho, rel=1e-9)
    assert res.certificate is None and "top" not in res.extra
    with pytest.raises(InputError, match=r"top = 2 needs a ranking method \(auto, fast\), not 'toy'") as e:
        solve(problem, "toy", top=2)
    assert e.value.field == "top"


def test_capabilities_reach_the_method(rng, monkeypatch):
    """A method declaring ranking and parallel gets ``top`` and ``jobs``; one without gets neither."""
    seen = {}

    def toy(problem, *, tol, progress, criterion, **options):
        seen.update(options)
        return exhaustive.search(problem, tol=tol, progress=progress, criterion=criterion)

    problem = make_problem(rng, 6, 2, 2)
    monkeypatch.setitem(METHODS, "toy", Method("toy", toy))
    solve(problem, "toy", jobs=2)
    assert seen == {}
    monkeypatch.setitem(METHODS, "toy", Method("toy", toy, ranking=True, parallel=True))
    solve(problem, "toy", top=2, jobs=2)
    assert seen == {"top": 2, "jobs": 2}


def test_sphere_grasp_result_has_a_status():
    """The Q1 optimizer on the sphere (no job, still a result): feasible, or timeout past its limit."""
    import numpy as np

    from rexfs.closure.q1_sos import optimize_sphere_grasp

    a = np.radians([0.0, 60.0, 150.0])
    res = optimize_sphere_grasp(np.column_stack([np.cos(a), np.sin(a), np.zeros(3)]), 0.5, 4, time_limit=0.0)
    assert res.status == status.TIMEOUT and res.status in VOCABULARY and len(res.history) == 1
