"""The Python API as a user meets it: the top-level names and their docstrings, a search result's short
repr, ``to_dict()`` (what ``result.json`` holds), ``plot()`` and ``save()``, the version in one place;
and progress: a bar on a terminal, spaced plain lines in a log, nothing with ``--quiet``."""

from __future__ import annotations

import importlib.metadata
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from matplotlib.figure import Figure

import rexfs
import rexfs.reporters as reporters
from rexfs.cli import main
from rexfs.experiments.runner import dashboard_line

from helpers import make_problem, write_square

ROOT = Path(__file__).resolve().parents[1]


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture(scope="module")
def case1():
    problem = rexfs.load_problem(ROOT / "configs/example_case1.toml")
    return problem, rexfs.solve(problem)


def test_every_public_name_is_there_and_documented():
    for name in rexfs.__all__:
        value = getattr(rexfs, name)
        if name != "__version__":
            assert (value.__doc__ or "").strip(), name
    assert "load_problem" in rexfs.__doc__ and callable(rexfs.load_problem)
    assert "N" in rexfs.GraspProblem.__doc__ and "outward" in rexfs.GraspProblem.__doc__
    assert "N m" in rexfs.wrench_set.WrenchSet.__doc__


def test_version_comes_from_the_package_metadata():
    assert rexfs.__version__ == importlib.metadata.version("rexfs")
    assert (ROOT / "rexfs" / "py.typed").exists()


def test_search_result_repr_is_one_informative_line(case1):
    problem, res = case1
    line = repr(res)
    assert len(line) < 200 and "\n" not in line, line
    assert line.startswith("SearchResult(status='optimal', rho=0.2858 N, contacts=[17, 36, 52], method='fast'")
    assert line.endswith(" s)") and len(repr(res.evaluation)) < 200


def test_to_dict_alone_has_the_contacts_points_normals_and_mu(case1):
    problem, res = case1
    doc = res.to_dict()
    idx = list(res.contacts)
    assert doc["contact_points"] == problem.candidates.points[idx].tolist()
    assert doc["contact_normals"] == problem.candidates.normals[idx].tolist()
    assert doc["contact_mu"] == problem.candidates.mu[idx].tolist()
    assert json.loads(json.dumps(doc, allow_nan=False)) == doc


def test_plot_returns_a_figure_and_save_writes_what_to_dict_says(case1, tmp_path):
    problem, res = case1
    fig = res.plot(tmp_path / "p.png")
    assert isinstance(fig, Figure) and fig.axes and (tmp_path / "p.png").stat().st_size > 1000
    out = res.save(tmp_path / "saved")
    assert json.loads((out / "result.json").read_text()) == res.to_dict()
    assert (out / "grasp.png").exists()


def test_a_log_gets_spaced_plain_lines(rng, monkeypatch):
    """stderr not a terminal: no carriage return, a line at once, then at most one per LOG_INTERVAL
    (shortened here so that the test is quick)."""
    monkeypatch.setattr(reporters, "LOG_INTERVAL", 0.2)  # the search runs ~1 s here
    log = io.StringIO()
    monkeypatch.setattr(sys, "stderr", log)
    rexfs.solve(make_problem(rng, 22, 3, 3), "exhaustive", progress=True)
    text = log.getvalue()
    assert "\r" not in text
    stamps = [float(m) for m in re.findall(r"^\[exhaustive +([0-9.]+)s\]", text, re.M)]
    assert len(stamps) >= 2 and stamps[0] < 0.2 and len(stamps) == len(text.splitlines())
    assert all(b - a >= 0.2 - 0.05 for a, b in zip(stamps, stamps[1:])), stamps  # the stamps print to 0.1 s


def test_a_terminal_gets_one_bar_with_the_combinations_left(rng, monkeypatch):
    tty = Terminal()
    monkeypatch.setattr(sys, "stderr", tty)
    problem = make_problem(rng, 14, 3, 3)
    rexfs.solve(problem, "exhaustive", progress=True)
    text = tty.getvalue()
    assert text.startswith("\rexhaustive:") and text.endswith("\n") and text.count("\n") == 1
    assert f"/{problem.combinations}" in text and " left" in text and "comb/s" in text


def test_cli_run_piped_has_no_carriage_return_and_quiet_prints_nothing(tmp_path, capsys):
    cfg = write_square(tmp_path)
    proc = subprocess.run([sys.executable, "-m", "rexfs", "run", str(cfg), "--out", str(tmp_path / "a")],
                          cwd=ROOT, capture_output=True, text=True, env={"PYTHONPATH": str(ROOT), "PATH": ""})
    assert proc.returncode == 0, proc.stderr
    assert "\r" not in proc.stderr + proc.stdout and proc.stderr.count("\n") <= 2, proc.stderr
    assert main(["run", str(cfg), "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_the_dask_dashboard_line():
    class Client:
        dashboard_link = "http://127.0.0.1:8787/status"
        scheduler = type("S", (), {"address": "tcp://127.0.0.1:8786"})()

        def __init__(self, services):
            self.services = services

        def scheduler_info(self):
            return {"services": self.services}

    assert dashboard_line(Client({"dashboard": 8787})) == "Dask dashboard: http://127.0.0.1:8787/status"
    assert dashboard_line(Client({})) == "Dask scheduler tcp://127.0.0.1:8786 serves no dashboard"
