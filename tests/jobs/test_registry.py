"""The job registry: the CLI, the runner and ``rexfs report`` consult only ``rexfs.jobs.JOBS``, and each
config file is read and parsed once."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import pytest

import rexfs.config.common
import rexfs.config.search
import rexfs.jobs
from rexfs.cli import main
from rexfs.jobs import JOBS, Job, job_of
from rexfs.status import exit_code
from rexfs.result import header, write_result
from rexfs import status

from helpers import SQUARE_CONFIG, write_square



@dataclass(frozen=True)
class EchoSpec:
    name: str
    value: float


@dataclass
class EchoResult:
    """The toy kind's result (the protocol of rexfs.result)."""

    name: str
    rho: float
    run: dict | None
    message: str = "echoed"
    counters = {}
    timings = {"wall": 0.0}

    @property
    def status(self):
        return status.TIMEOUT if self.rho < 0 else status.OPTIMAL

    def to_dict(self):
        return {**header(self.name, "echo", self.run), "rho": self.rho, "message": self.message,
                "status": self.status, "counters": self.counters, "timings": self.timings}


def _echo_job() -> Job:
    """A toy job kind: ``[echo] value = x`` -> result.json with rho = x (status optimal, or timeout)."""

    def parse(doc, source, base_dir, *, name=None):
        from rexfs.errors import InputError

        v = (doc.get("echo") or {}).get("value")
        if not isinstance(v, (int, float)):
            raise InputError("must be a number", source=source, field="echo.value")
        return EchoSpec(str(doc.get("name", name or Path(source).stem)), float(v))

    def run(spec, out_dir, *, progress=True, deadline=None, extra=None):
        return write_result(EchoResult(spec.name, spec.value, extra), out_dir)

    return Job("echo", parse, run, lambda r: f"{r['name']}: {r['status']} echo={r['rho']}",
               lambda d: {"echoed": d.get("rho")}, ("echoed",))


def test_every_kind_registered_under_its_name():
    assert tuple(JOBS) == rexfs.jobs.names() == ("search", "closure", "reach", "grasp")
    for name, job in JOBS.items():
        assert job.name == name and callable(job.parse) and callable(job.run) and job.columns
    assert job_of({}) is JOBS["search"]
    assert not hasattr(rexfs.config.search, "ALL_JOBS") and not hasattr(rexfs.config.search, "read_job")


def test_unknown_job_names_the_registered_kinds(tmp_path, capsys):
    cfg = tmp_path / "x.toml"
    cfg.write_text('job = "dance"\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("rexfs: error: " + str(cfg) + ": job: unknown job 'dance' (this version runs: search, closure, "
                   "reach, grasp)")
    assert not (tmp_path / "out").exists()


def test_exit_code_from_the_shared_status_vocabulary():
    assert exit_code(status.OPTIMAL) == 0 and exit_code(status.INFEASIBLE) == 0
    assert (exit_code(status.NUMERICAL_FAILURE), exit_code(status.TIMEOUT),
            exit_code(status.INTERRUPTED)) == (3, 4, 130)


def test_a_new_kind_is_one_registry_entry(tmp_path, capsys, monkeypatch):
    """Registered, a toy kind runs through `rexfs run`, a sweep and `rexfs report` with no other change."""
    monkeypatch.setitem(JOBS, "echo", _echo_job())
    cfg = tmp_path / "e.toml"
    cfg.write_text('job = "echo"\n[echo]\nvalue = 2.5\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "one")]) == 0
    assert "e: optimal echo=2.5 -> " in capsys.readouterr().out
    assert json.loads((tmp_path / "one" / "result.json").read_text())["rho"] == 2.5
    cfg.write_text('job = "echo"\n[echo]\nvalue = -1\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "two"), "--quiet"]) == 4  # timeout: the shared map
    cfg.write_text('job = "echo"\n[echo]\nvalue = "x"\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "bad")]) == 2
    assert "e.toml: echo.value: must be a number" in capsys.readouterr().err
    sw = tmp_path / "s.sweep.toml"
    cfg.write_text('job = "echo"\n[echo]\nvalue = 1.0\n')
    sw.write_text('base = "e.toml"\nname = "grid"\n[grid]\n"echo.value" = [1.0, 3.0]\n')
    assert main(["sweep", str(sw), "--out", str(tmp_path / "sw"), "--jobs", "1", "--quiet"]) == 0
    with open(tmp_path / "sw" / "index.csv") as fh:
        assert sorted(float(r["rho"]) for r in csv.DictReader(fh)) == [1.0, 3.0]
    assert main(["report", str(tmp_path / "sw")]) == 0
    md = (tmp_path / "sw" / "report.md").read_text()
    assert "## echo (2)" in md and "echoed" in md


def test_a_file_is_read_and_parsed_once(tmp_path, monkeypatch):
    cfg = write_square(tmp_path, SQUARE_CONFIG + "[output]\nplot = false\n", name="square.toml")
    reads, parses = [], []
    real_read, real_parse = rexfs.config.common.read_toml, rexfs.config.search.parse_config
    monkeypatch.setattr(rexfs.config.common, "read_toml", lambda p: reads.append(p) or real_read(p))
    monkeypatch.setattr(rexfs.config.search, "parse_config",
                        lambda *a, **k: parses.append(k["source"]) or real_parse(*a, **k))
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert reads.count(cfg) == 1 and parses.count(str(cfg)) == 1  # (the resolved config.toml is re-read for its digest)


def test_reach_loads_its_urdf_once(tmp_path, monkeypatch):
    import rexfs.robots.chain

    loads = []
    real = rexfs.robots.chain.load_urdf
    monkeypatch.setattr(rexfs.robots.chain, "load_urdf", lambda p: loads.append(p) or real(p))
    cfg = tmp_path / "r.toml"
    cfg.write_text('job = "reach"\nname = "r"\n[reach]\ntarget = [0.5, 0.0, 0.4]\nmax_iter = 2\nrestarts = 1\n'
                   '[output]\nplot = false\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert len(loads) == 1
    assert json.loads((tmp_path / "out" / "result.json").read_text())["n_targets"] == 1


@pytest.mark.parametrize("kind", ["closure", "reach", "grasp"])
def test_search_options_reach_only_search(kind):
    assert JOBS[kind].options is None and JOBS["search"].options is not None
