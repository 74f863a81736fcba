"""The fast search's anytime trace: the incumbent never rises, the proved lower bound never
exceeds the optimum the exhaustive search finds, the gap closes when the search finishes; result.json
carries it and ``rexfs run`` draws it (gap.png); the traced search finds the exhaustive search's optimum."""

import json

import numpy as np
import pytest

import rexfs.search.fast as fast
import rexfs.search.progress as progress_mod
from rexfs import solve
from rexfs.cli import main
from rexfs.geometry import paper_prism
from rexfs import GraspProblem
from rexfs import wrench_set as ws
from rexfs.search.progress import SearchTimeout
from rexfs.viz.plots import plot_gap

from helpers import make_problem


def prism(size, m):
    obj, cands = paper_prism(*size)
    return GraspProblem(cands, ws.paper_box(obj.measure, obj.gamma), m)


def check_trace(trace, optimum):
    """Times ascend, incumbents never rise, every lower bound is <= the incumbent and <= ``optimum``."""
    t, inc, low = (np.array(trace[k], dtype=float) for k in ("time_s", "incumbent", "lower_bound"))
    assert len(t) == len(inc) == len(low) <= fast.TRACE_LENGTH
    assert (np.diff(t) >= 0).all()
    found = ~np.isnan(inc)  # None (no grasp yet) reads as nan
    assert (np.diff(inc[found]) <= 0).all()
    assert (low[found] <= inc[found]).all()
    assert (low <= optimum * (1 + 1e-9)).all()


@pytest.mark.parametrize("dim,n,m,seed", [(2, 14, 3, 0), (3, 12, 3, 1), (3, 11, 4, 2), (2, 13, 4, 3)])
def test_trace_bounds_the_exhaustive_optimum_and_closes(dim, n, m, seed):
    rng = np.random.default_rng(7000 + seed)
    p = make_problem(rng, n, dim, m, l=5, mu=rng.uniform(0.3, 0.8))
    ex = solve(p, "exhaustive")
    res = solve(p, "fast")
    assert res.status == ex.status
    trace = res.to_dict()["trace"]
    if ex.status != "optimal":
        assert trace["lower_bound"][-1] == "inf" and trace["incumbent"][-1] is None
        return
    check_trace(trace, ex.rho)
    assert trace["incumbent"][0] is None and trace["lower_bound"][0] == 0.0  # the start
    assert trace["incumbent"][-1] == pytest.approx(ex.rho, rel=1e-6)
    assert trace["lower_bound"][-1] == trace["incumbent"][-1]  # finished: gap 0


def test_trace_of_a_stopped_search_ends_at_its_lower_bound(monkeypatch):
    """Stopped mid-search (the deadline check fires), the trace's last point is the anytime answer,
    below the optimum that the finished search certifies."""
    p = prism((5, 2), 4)
    optimum = solve(p, "fast").rho
    real, calls, stop_at = progress_mod.check_stop, [0], [np.inf]

    def check(label="run", deadline=None):
        calls[0] += 1
        if calls[0] >= stop_at[0]:
            raise SearchTimeout(f"{label} passed its time limit")
        return real(label, deadline)

    monkeypatch.setattr(progress_mod, "check_stop", check)
    solve(p, "fast")  # counts the checks of a whole search
    calls[0], stop_at[0] = 0, calls[0] * 0.8
    res = solve(p, "fast")
    assert res.status == "timeout"
    trace = res.to_dict()["trace"]
    check_trace(trace, optimum)
    assert trace["lower_bound"][-1] == pytest.approx(res.extra["lower_bound"], rel=1e-12)
    assert trace["incumbent"][-1] == pytest.approx(res.rho, rel=1e-6)
    assert res.extra["lower_bound"] < res.rho


def test_trace_length_is_bounded(monkeypatch):
    monkeypatch.setattr(fast, "TRACE_LENGTH", 4)
    monkeypatch.setattr(fast, "TRACE_INTERVAL", 0.0)  # a point at every batch
    p = prism((5, 2), 4)
    res = solve(p, "fast")
    trace = res.to_dict()["trace"]
    check_trace(trace, res.rho)
    assert trace["incumbent"][0] is None and trace["lower_bound"][-1] == trace["incumbent"][-1]


@pytest.mark.parametrize("size,m", [((4, 2), 3), ((5, 2), 2)])
def test_the_traced_search_finds_the_exhaustive_optimum(size, m):
    """The search whose trace is read finds what the exhaustive search (an independent method) finds,
    and its trace ends at that optimum (finished: the proved lower bound is the optimum)."""
    p = prism(size, m)
    ref, new = solve(p, "exhaustive"), solve(p, "fast")
    assert (ref.status, ref.contacts) == (new.status, new.contacts)
    trace = new.to_dict()["trace"]
    if ref.rho is None:  # infeasible: nothing found, the bound infinite
        assert new.rho is None and trace["incumbent"][-1] is None and trace["lower_bound"][-1] == "inf"
        return
    assert new.rho == pytest.approx(ref.rho, rel=1e-6)
    assert trace["lower_bound"][-1] == pytest.approx(ref.rho, rel=1e-6)


def test_run_writes_trace_and_gap_plot(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "configs/example_case1.toml", "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "result.json").read_text())
    check_trace(doc["trace"], doc["rho"])
    assert doc["trace"]["lower_bound"][-1] == pytest.approx(doc["rho"], rel=1e-6)
    assert doc["files"]["gap_plot"] == "gap.png" and (out / "gap.png").stat().st_size > 0
    assert main(["verify", str(out)]) == 0


def test_plot_gap_refuses_a_ragged_trace(tmp_path):
    with pytest.raises(ValueError, match="equally long"):
        plot_gap(tmp_path / "g.png", {"time_s": [0.0, 1.0], "incumbent": [None], "lower_bound": [0.0, 0.0]})
    assert not (tmp_path / "g.png").exists()
