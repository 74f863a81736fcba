"""Anytime answers: --timeout, SIGINT and SIGTERM keep the incumbent, a proved lower bound and the gap."""

import json
import os
import resource
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import rexfs.bmi.sequential_sdp as sequential_sdp
import rexfs.search.progress as progress_mod
from rexfs.cli import main
from rexfs.config.search import load_config
from rexfs.exit_codes import INTERRUPTED, TIMEOUT
from rexfs.search import solve
from rexfs.search.common import evaluate
from rexfs.reporters import LOG_INTERVAL
from rexfs.search.progress import SearchTimeout

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}

CASE = """
name = "c1"
[object]
type = "paper_case1"
[sampling]
count = {count}
corner_margin = 0.1
[task]
type = "paper_planar"
[grasp]
fingers = 3
mu = 0.3
[search]
method = "{method}"
progress = false
"""


def write_case(tmp_path, count=40, method="fast"):
    path = tmp_path / "case.toml"
    path.write_text(textwrap.dedent(CASE.format(count=count, method=method)))
    return path


def stop_after(monkeypatch, calls):
    """Make the run's stop check fire at its ``calls``-th call (a deadline passing mid-search)."""
    real, count = progress_mod.check_stop, [0]

    def check(label="run", deadline=None):
        count[0] += 1
        if count[0] >= calls:
            raise SearchTimeout(f"{label} passed its time limit")
        real(label, deadline)

    monkeypatch.setattr(progress_mod, "check_stop", check)
    monkeypatch.setattr(sequential_sdp, "check_stop", check)


@pytest.mark.parametrize("method", ["fast", "exhaustive", "paper"])
def test_stopped_search_bounds_the_optimum(tmp_path, monkeypatch, method):
    problem = load_config(write_case(tmp_path, 16)).problem
    opt = solve(problem, "exhaustive").rho
    seen_incumbent = False
    for calls in (1, 3, 30, 300):
        with monkeypatch.context() as m:
            stop_after(m, calls)
            res = solve(problem, method)
        if res.status == "optimal":  # finished before the stop
            assert abs(res.rho - opt) <= 1e-6 * opt
            continue
        assert res.status == "timeout" and res.certificate is None
        lb = res.extra["lower_bound"]
        assert 0 <= lb <= opt * (1 + 1e-9)  # proved: never above the optimum
        if res.rho is None:
            assert res.contacts == () and res.extra["gap"] is None
            continue
        seen_incumbent = True
        assert res.rho >= opt * (1 - 1e-9) and lb <= res.rho
        assert abs(res.rho - evaluate(problem, res.contacts).rho) <= 1e-9 * res.rho  # its exact rho
        assert res.extra["gap"] == pytest.approx((res.rho - lb) / res.rho)
        assert res.extra["stopped_after_s"] >= 0
    assert seen_incumbent


def test_fast_bound_is_tight_when_stopped_late(tmp_path, monkeypatch):
    problem = load_config(write_case(tmp_path, 40)).problem
    done = solve(problem, "fast")
    with monkeypatch.context() as m:
        stop_after(m, 40)
        res = solve(problem, "fast")
    assert res.status == "timeout"
    assert 0 < res.extra["lower_bound"] <= done.rho <= res.rho  # the dual bounds prove something


def test_deadline_in_the_past_returns_at_once(tmp_path):
    problem = load_config(write_case(tmp_path, 40)).problem
    t0 = time.perf_counter()
    res = solve(problem, "fast", deadline=time.monotonic() - 1)
    assert res.status == "timeout" and res.rho is None and res.extra["lower_bound"] == 0.0
    assert time.perf_counter() - t0 < 1.0


def test_cli_timeout_keeps_the_single_run_layout(tmp_path, capsys):
    cfg = write_case(tmp_path, 120, "exhaustive")
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--timeout", "0.3", "--quiet"]) == TIMEOUT
    files = sorted(p.name for p in out.iterdir())
    assert files in (["candidates.csv", "config.toml", "result.json"],
                     ["candidates.csv", "config.toml", "grasp.png", "result.json"])  # no certificate
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "timeout"
    for key in ("rho", "contacts", "lower_bound", "gap", "stopped_after_s"):
        assert key in doc
    assert doc["lower_bound"] == 0.0  # all exhaustive can prove about the combinations it did not see
    if doc["rho"] is not None:
        assert doc["gap"] == pytest.approx(1.0) and len(doc["contacts"]) == 3
    assert "Traceback" not in capsys.readouterr().err
    assert not list(tmp_path.glob(".out.*"))  # no staging folder left


def _signalled_run(tmp_path, sig):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "rexfs.cli", "run", str(ROOT / "configs" / "paper_prism3d.toml"),
                             "--method", "exhaustive", "--out", str(out)], env=ENV, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()  # the search's first progress line: it is running
    while line.startswith("rexfs: reading"):  # the slow-load notice (a loaded machine)
        line = proc.stderr.readline()
    assert line.startswith("[exhaustive"), line
    time.sleep(1.0)
    t0 = time.monotonic()
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=30)
    return proc.returncode, time.monotonic() - t0, out, stdout, stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_writes_the_interrupted_result(tmp_path, sig):
    rc, waited, out, stdout, stderr = _signalled_run(tmp_path, sig)
    assert rc == INTERRUPTED and waited < 5
    assert "Traceback" not in stderr
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "interrupted" and doc["lower_bound"] == 0.0
    assert signal.Signals(sig).name in doc["message"]
    assert doc["counters"]["subproblem1"] > 0
    assert not (out / "certificate.json").exists()
    assert "interrupted" in stdout


def test_large_instance_shows_progress_at_once_with_bounded_memory(tmp_path):
    """20,000 candidates: a progress line within 2 s of the search's start (none closer than
    LOG_INTERVAL to the next in a pipe), the timeout honoured
    within about a second, memory bounded (the pool's per-node maxima are capped)."""
    rng = np.random.default_rng(0)
    p = rng.normal(size=(20000, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    rows = "\n".join(",".join(f"{v:.9f}" for v in (*q, *q)) for q in p)
    (tmp_path / "cands.csv").write_text("x,y,z,nx,ny,nz\n" + rows + "\n")
    (tmp_path / "big.toml").write_text(textwrap.dedent("""
        [candidates]
        file = "cands.csv"
        [task]
        vertices = [[0, 0, 0.2, 0, 0, 0], [0, 0, -0.2, 0, 0, 0], [0.2, 0, 0, 0, 0.01, 0], [0, 0.2, 0, 0.01, 0, 0]]
        [grasp]
        fingers = 4
        mu = 0.5
        """))  # 4 fingers: far from done in 7 s (3 fingers on 20,000 candidates now finish in about 7 s)
    out = tmp_path / "out"
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "rexfs.cli", "run", str(tmp_path / "big.toml"), "--out", str(out),
                             "--timeout", "7"], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stderr.readline()
    t_first = time.monotonic() - t0
    stdout, stderr = proc.communicate(timeout=60)
    wall = time.monotonic() - t0
    rss_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    assert first.startswith(("[fast", "rexfs: reading")), first  # the search, or the slow-load notice
    doc = json.loads((out / "result.json").read_text())
    assert proc.returncode == TIMEOUT and doc["status"] == "timeout"
    assert t_first < 2.0 + 2.0 + _startup_s(), (t_first, first)  # 2 s for reading the 20,000-row CSV
    stamps = [float(line.split("]")[0].split()[1].rstrip("s")) for line in (first + stderr).splitlines()
              if line.startswith("[fast")]
    assert stamps[0] < 0.5  # at once, then (stderr is a pipe) at most one per LOG_INTERVAL, no carriage return
    assert all(b - a >= LOG_INTERVAL - 0.1 for a, b in zip(stamps, stamps[1:])), stamps
    assert "\r" not in first + stderr
    assert wall < 7 + 4 + _startup_s()  # the deadline counts from the run's start
    assert rss_mb < 900, rss_mb


def _startup_s() -> float:
    """Seconds to start Python and import rexfs here (the CLI's start before the search)."""
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-c", "import rexfs.cli, rexfs.search, rexfs.config.search"], env=ENV, check=True)
    return time.monotonic() - t0


def test_closure_and_reach_honour_the_deadline(tmp_path):
    from rexfs.closure.job import run_closure
    from rexfs.robots.reach_job import run_reach

    doc = {"job": "closure", "name": "sph", "closure": {"shape": "sphere", "contacts": 3}}
    res = run_closure(doc, str(tmp_path / "c.toml"), tmp_path / "c", "sph", deadline=time.monotonic() - 1).to_dict()
    assert res["status"] == "timeout" and res["attempts"] == [] and res["sdp_calls"] == 0
    assert json.loads((tmp_path / "c" / "result.json").read_text())["status"] == "timeout"
    doc = {"job": "reach", "name": "r", "reach": {"targets": [[0.5, 0.0, 0.4], [0.4, 0.1, 0.5]]},
           "output": {"plot": False}}
    res = run_reach(doc, str(tmp_path / "r.toml"), tmp_path / "r", "r", deadline=time.monotonic() - 1).to_dict()
    assert res["status"] == "timeout" and res["answers"] == [] and res["n_targets_asked"] == 2


def test_reach_keeps_the_targets_it_finished(tmp_path, monkeypatch):
    from rexfs.robots.reach_job import run_reach

    doc = {"job": "reach", "name": "r", "reach": {"targets": [[0.5, 0.0, 0.4], [0.4, 0.1, 0.5]]},
           "output": {"plot": False}}
    full = run_reach(doc, str(tmp_path / "r.toml"), tmp_path / "r", "r").to_dict()
    calls = sum(a["sdp_calls"] for a in full["answers"][:1])
    stop_after(monkeypatch, calls + 1)  # stop in the second target's first SDP
    res = run_reach(doc, str(tmp_path / "r.toml"), tmp_path / "r2", "r").to_dict()
    assert res["status"] == "timeout" and len(res["answers"]) == 1
    assert res["answers"][0]["outcome"] == full["answers"][0]["outcome"]


def test_grasp_job_timeout_from_the_cli(tmp_path):
    out = tmp_path / "g"
    rc = main(["run", str(ROOT / "configs" / "robot" / "cylinder_grasp.toml"), "--out", str(out), "--timeout",
               "0.05", "--quiet"])
    doc = json.loads((out / "result.json").read_text())
    assert rc == TIMEOUT and doc["status"] == "timeout" and doc["chosen"] is None
    assert doc["search"]["status"] == "timeout" and "lower_bound" in doc["search"]


def test_closure_timeout_from_the_cli(tmp_path):
    out = tmp_path / "c"
    rc = main(["run", str(ROOT / "configs" / "closure" / "cube_4_linearized.toml"), "--out", str(out),
               "--timeout", "0.5", "--quiet"])
    doc = json.loads((out / "result.json").read_text())
    assert rc == TIMEOUT and doc["status"] == "timeout"
    assert doc["timings"]["wall"] < 3
