"""The experiment runner: sweeps, batches, resumption, failures, timeouts, joblib and Dask."""

import csv
import json
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from rexfs.cli import main
from rexfs.experiments import expand_sweep, run_sweep, specs_from_configs

CASE = """
name = "c1"
[object]
type = "paper_case1"
[sampling]
count = 40
corner_margin = 0.1
[task]
type = "paper_planar"
[grasp]
fingers = 2
mu = 0.3
[search]
method = "fast"
"""

SWEEP = """
base = "case.toml"
name = "t1"
[grid]
"grasp.mu" = [0.2, 0.4]
"grasp.fingers" = [2, 3]
"""


def make_sweep(tmp_path, sweep=SWEEP, case=CASE):
    (tmp_path / "case.toml").write_text(textwrap.dedent(case))
    (tmp_path / "sweep.toml").write_text(textwrap.dedent(sweep))
    return tmp_path / "sweep.toml"


def summary(rows):
    return {r["run_id"]: (r["status"], None if r["rho"] is None else round(float(r["rho"]), 9), r["contacts"])
            for r in rows}


def test_sweep_expands_grid_with_stable_ids(tmp_path):
    sw = make_sweep(tmp_path)
    name, specs = expand_sweep(sw)
    assert name == "t1" and len(specs) == 4
    assert [s.fields for s in specs][0] == {"grasp.mu": 0.2, "grasp.fingers": 2}
    assert len({s.run_id for s in specs}) == 4
    assert [s.run_id for s in expand_sweep(sw)[1]] == [s.run_id for s in specs]  # stable
    assert Path(specs[0].document["object"].get("file", "/")).is_absolute()


def test_sweep_writes_index_and_resumes(tmp_path):
    sw = make_sweep(tmp_path)
    out = tmp_path / "out"
    rows = run_sweep(sw, out, jobs=2, quiet=True)
    assert {r["status"] for r in rows} == {"optimal"}
    index = (out / "index.csv").read_text().splitlines()
    assert index[0].startswith("run_id,grasp.mu,grasp.fingers,status,rho,wall_s")
    assert len(index) == 5
    for r in rows:
        folder = out / r["folder"]
        assert (folder / "config.toml").exists() and (folder / "result.json").exists()
        assert json.loads((folder / "result.json").read_text())["run_id"] == r["run_id"]
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("result.json")}
    again = run_sweep(sw, out, jobs=2, quiet=True)
    assert summary(again) == summary(rows)
    assert {p: p.stat().st_mtime_ns for p in out.rglob("result.json")} == stamps  # nothing redone


def test_bad_grid_value_exits_2_before_any_run(tmp_path, capsys):
    sw = make_sweep(tmp_path, SWEEP.replace('"grasp.fingers" = [2, 3]', '"grasp.contact" = ["point", "bogus"]'))
    out = tmp_path / "out"
    assert main(["sweep", str(sw), "--out", str(out), "--jobs", "2", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grasp.contact" in err[0] and "bogus" in err[0] and "Traceback" not in err[0]
    assert not out.exists()  # nothing ran, nothing written


def test_broken_run_does_not_stop_the_sweep(tmp_path, monkeypatch):
    import rexfs.cli

    sw = make_sweep(tmp_path)
    real = rexfs.cli.run_search

    def flaky(cfg, folder, **kw):  # a failure only the run itself meets (jobs = 1: in this process)
        if cfg.problem.fingers == 3 and abs(cfg.problem.candidates.mu[0] - 0.4) < 1e-12:
            raise RuntimeError("solver exploded")
        return real(cfg, folder, **kw)

    monkeypatch.setattr(rexfs.cli, "run_search", flaky)
    out = tmp_path / "out"
    assert main(["sweep", str(sw), "--out", str(out), "--jobs", "1", "--quiet"]) == 1
    with open(out / "index.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted(r["status"] for r in rows) == ["error", "optimal", "optimal", "optimal"]
    broken = next(r for r in rows if r["status"] == "error")
    err = json.loads((out / broken["folder"] / "error.json").read_text())
    assert "solver exploded" in err["message"] and "Traceback" in err["traceback"]
    assert (out / broken["folder"] / "config.toml").exists() and not (out / broken["folder"] / "result.json").exists()
    # retried only when asked: then it runs (and now passes)
    monkeypatch.setattr(rexfs.cli, "run_search", real)
    assert {r["status"] for r in run_sweep(sw, out, jobs=1, quiet=True)} == {"optimal", "error"}
    assert {r["status"] for r in run_sweep(sw, out, jobs=1, quiet=True, retry_failed=True)} == {"optimal"}
    assert not (out / broken["folder"] / "error.json").exists()  # the folder was replaced as a whole


def test_timeout_is_reported(tmp_path):
    case = CASE.replace('method = "fast"', 'method = "exhaustive"').replace("count = 40", "count = 56")
    sw = make_sweep(tmp_path, SWEEP.replace('[0.2, 0.4]', '[0.3]').replace("[2, 3]", "[3]"), case)
    rows = run_sweep(sw, tmp_path / "out", jobs=1, timeout=0.5, quiet=True)
    assert rows[0]["status"] == "timeout"
    folder = tmp_path / "out" / rows[0]["folder"]
    res = json.loads((folder / "result.json").read_text())  # the anytime result, not an error
    assert res["status"] == "timeout" and res["lower_bound"] == 0.0 and "stopped_after_s" in res
    assert not (folder / "error.json").exists() and not (folder / "certificate.json").exists()


def test_killed_sweep_completes_on_rerun(tmp_path):
    sw = make_sweep(tmp_path, SWEEP.replace("[0.2, 0.4]", "[0.15, 0.2, 0.3, 0.4, 0.5, 0.6]"))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "rexfs", "sweep", str(sw), "--out", str(out), "--jobs", "1",
                             "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while len(list(out.rglob("result.json"))) < 2 and time.time() - t0 < 120:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done_before = {p: p.read_bytes() for p in out.rglob("result.json")}
    assert 2 <= len(done_before) < 12
    rows = run_sweep(sw, out, jobs=2, quiet=True)
    assert len(rows) == 12 and {r["status"] for r in rows} == {"optimal"}
    for p, content in done_before.items():
        assert p.read_bytes() == content  # finished runs were not redone
    for r in rows:
        json.loads((out / r["folder"] / "result.json").read_text())  # every result is whole


def test_dask_local_cluster_matches_joblib(tmp_path):
    pytest.importorskip("dask.distributed")
    sw = make_sweep(tmp_path)
    a = run_sweep(sw, tmp_path / "joblib", jobs=2, quiet=True)
    b = run_sweep(sw, tmp_path / "dask", dask_local=2, quiet=True)
    assert summary(a) == summary(b)
    for r in a:
        ra = json.loads((tmp_path / "joblib" / r["folder"] / "result.json").read_text())
        rb = json.loads((tmp_path / "dask" / r["folder"] / "result.json").read_text())
        for key in ("status", "rho", "contacts", "rho_per_vertex", "worst_forces"):
            assert ra[key] == rb[key]


def test_batch_of_configs_and_folder(tmp_path):
    (tmp_path / "cfgs").mkdir()
    for mu in (0.3, 0.5):
        (tmp_path / "cfgs" / f"c{mu}.toml").write_text(textwrap.dedent(CASE).replace("mu = 0.3", f"mu = {mu}")
                                                      .replace('name = "c1"', f'name = "c{mu}"'))
    assert len(specs_from_configs([tmp_path / "cfgs"])) == 2
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "cfgs"), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    assert len(list(out.rglob("result.json"))) == 2 and (out / "index.csv").exists()


def test_report_tables_and_plots(tmp_path, capsys):
    sw = make_sweep(tmp_path)
    out = tmp_path / "out"
    run_sweep(sw, out, jobs=2, quiet=True)
    assert main(["report", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert md.count("| optimal |") == 4
    assert (out / "rho_vs_mu.png").read_bytes()[:4] == b"\x89PNG"


def test_sweep_over_closure_configs(tmp_path):
    """Sweeps run force-closure jobs too, and resume them."""
    (tmp_path / "sphere.toml").write_text('job = "closure"\nname = "sph"\n[closure]\nshape = "sphere"\ncontacts = 3\n')
    (tmp_path / "sweep.toml").write_text('base = "sphere.toml"\n[grid]\n"closure.mu" = [0.4, 0.6]\n')
    rows = run_sweep(tmp_path / "sweep.toml", tmp_path / "out", jobs=1, quiet=True)
    assert [r["status"] for r in rows] == ["feasible", "feasible"]
    again = run_sweep(tmp_path / "sweep.toml", tmp_path / "out", jobs=1, quiet=True)
    assert [r["status"] for r in again] == ["feasible", "feasible"]
