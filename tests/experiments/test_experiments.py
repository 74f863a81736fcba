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
from rexfs.experiments.runner import expand_sweep, run_sweep, specs_from_configs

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
    import rexfs.jobs.search

    sw = make_sweep(tmp_path)
    real = rexfs.jobs.search.run_search

    def flaky(cfg, folder, **kw):  # a failure only the run itself meets (jobs = 1: in this process)
        if cfg.problem.fingers == 3 and abs(cfg.problem.candidates.mu[0] - 0.4) < 1e-12:
            raise RuntimeError("solver exploded")
        return real(cfg, folder, **kw)

    monkeypatch.setattr(rexfs.jobs.search, "run_search", flaky)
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
    monkeypatch.setattr(rexfs.jobs.search, "run_search", real)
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
    import dask.distributed  # noqa: F401 -- the test extra installs it: a missing Dask fails, never skips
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


def test_sweep_resolves_a_relative_urdf_against_the_sweep_file(tmp_path):
    """A base config's ``robot.urdf`` is relative to its own folder, not to the run folder."""
    from rexfs.robots.models import BUILTIN_URDF

    (tmp_path / "hand.urdf").write_text(Path(BUILTIN_URDF).read_text())
    (tmp_path / "reach.toml").write_text('job = "reach"\nname = "r"\n[robot]\nurdf = "hand.urdf"\n'
                                         "[reach]\ntarget = [0.5, -0.2, 0.4]\n")
    (tmp_path / "s.sweep.toml").write_text('base = "reach.toml"\nname = "s"\n[grid]\n"reach.max_iter" = [50, 60]\n')
    rows = run_sweep(tmp_path / "s.sweep.toml", tmp_path / "out", jobs=1, quiet=True)
    assert [r["status"] for r in rows] != [] and all(r["status"] not in ("error",) for r in rows), rows


def test_unknown_grid_key_exits_2_before_any_run(tmp_path, capsys):
    sw = make_sweep(tmp_path, SWEEP.replace('"grasp.fingers"', '"grasp.muu"'))
    out = tmp_path / "out"
    assert main(["sweep", str(sw), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grasp.muu" in err[0] and "unknown key" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("name", ["../../evil", "/tmp/rexfs-evil-abs", "..", "a/b"])
def test_names_never_write_outside_the_output_root(tmp_path, capsys, name):
    sw = make_sweep(tmp_path, SWEEP.replace('name = "t1"', f"name = {json.dumps(name)}"))
    out = tmp_path / "deep" / "out"
    assert main(["sweep", str(sw), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ": name: " in err[0]
    assert not (tmp_path / "deep").exists() and not list(tmp_path.glob("evil*"))
    # the same name in a config of a batch
    (tmp_path / "cfgs").mkdir()
    (tmp_path / "cfgs" / "a.toml").write_text(textwrap.dedent(CASE).replace('name = "c1"', f"name = {json.dumps(name)}"))
    assert main(["run", str(tmp_path / "cfgs"), "--out", str(out), "--quiet", "--jobs", "1"]) == 2
    assert ": name: " in capsys.readouterr().err
    assert not (tmp_path / "deep").exists() and not Path("/tmp/rexfs-evil-abs-" ).exists()


def test_two_sweeps_into_one_folder_keep_each_others_rows(tmp_path):
    sw = make_sweep(tmp_path)
    (tmp_path / "other.toml").write_text('base = "case.toml"\nname = "t2"\n[grid]\n"grasp.mu" = [0.25]\n')
    out = tmp_path / "out"
    run_sweep(sw, out, jobs=1, quiet=True)
    run_sweep(tmp_path / "other.toml", out, jobs=1, quiet=True)
    with open(out / "index.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 5 and {r["folder"].split("-")[0] for r in rows} == {"t1", "t2"}
    assert all((out / r["folder"] / "result.json").exists() for r in rows)
    run_sweep(sw, out, jobs=1, quiet=True)  # rerunning the first keeps the second's row
    with open(out / "index.csv") as fh:
        assert len(list(csv.DictReader(fh))) == 5


def test_concurrent_index_writes_are_merged(tmp_path):
    from rexfs.experiments.runner import write_index

    out = tmp_path / "out"
    out.mkdir()
    code = ("import sys; from pathlib import Path; from rexfs.experiments.runner import write_index\n"
            "k = sys.argv[1]\n"
            "for i in range(40):\n"
            "    write_index(Path(sys.argv[2]), [{'run_id': f'{k}{i}', 'status': 'optimal', 'folder': f'{k}{i}'}], [])\n")
    env = {**__import__("os").environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    procs = [subprocess.Popen([sys.executable, "-c", code, k, str(out)], env=env) for k in "ab"]
    assert [p.wait(timeout=60) for p in procs] == [0, 0]
    with open(out / "index.csv") as fh:
        ids = {r["run_id"] for r in csv.DictReader(fh)}
    assert ids == {f"{k}{i}" for k in "ab" for i in range(40)}
    write_index(out, [{"run_id": "a0", "status": "error", "folder": "a0"}], [])  # same id: replaced
    with open(out / "index.csv") as fh:
        assert [r["status"] for r in csv.DictReader(fh) if r["run_id"] == "a0"] == ["error"]


def _children(pid):
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_killing_the_sweep_stops_its_workers(tmp_path):
    case = CASE.replace('method = "fast"', 'method = "exhaustive"').replace("count = 40", "count = 30")
    sw = make_sweep(tmp_path, SWEEP.replace("[0.2, 0.4]", str([round(0.2 + 0.01 * i, 2) for i in range(12)]))
                    .replace("[2, 3]", "[3]"), case)
    out = tmp_path / "out"
    env = {**__import__("os").environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen([sys.executable, "-m", "rexfs", "sweep", str(sw), "--out", str(out), "--jobs", "2",
                             "--quiet"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while len(list(out.glob(".t1-*"))) < 2 and time.time() - t0 < 120:  # two runs staged: both workers busy
        time.sleep(0.05)
    workers = [c for c in _children(proc.pid)]
    assert workers
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    time.sleep(2.0)
    folders = sorted(p.name for p in out.iterdir())
    assert not any(_alive(w) for w in workers)
    time.sleep(3.0)
    assert sorted(p.name for p in out.iterdir()) == folders  # no new runs started
    assert len(list(out.glob("t1-*"))) < 12
    assert not [p for p in out.iterdir() if p.name.startswith(".t1-")]  # no half-written run folders


def test_dask_address_errors_are_one_line(tmp_path, capsys):
    import dask.distributed  # noqa: F401 -- the test extra installs it: a missing Dask fails, never skips
    sw = make_sweep(tmp_path)
    assert main(["sweep", str(sw), "--out", str(tmp_path / "a"), "--dask", "not a url", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--dask" in err[0]
    t0 = time.time()
    assert main(["sweep", str(sw), "--out", str(tmp_path / "b"), "--dask", "tcp://127.0.0.1:9999", "--quiet"]) == 2
    assert time.time() - t0 < 15
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--dask" in err[0] and "Traceback" not in err[0]


def test_a_sweep_over_margins_prices_robustness(tmp_path):
    """Margins are config fields like any other, so a sweep prices them; each run certifies its
    robust problem (result.json says which margins), load exactly (1 + l) rho, friction monotone."""
    sw = make_sweep(tmp_path, sweep="""
        base = "case.toml"
        name = "m"
        [grid]
        "grasp.fingers" = [3]
        "grasp.friction_margin" = [0.0, 0.2]
        "task.load_margin" = [0.0, 0.1]
        """)
    rows = run_sweep(sw, tmp_path / "out", jobs=1, quiet=True)
    assert {r["status"] for r in rows} == {"optimal"}
    rho = {}
    for r in rows:
        res = json.loads((tmp_path / "out" / r["folder"] / "result.json").read_text())
        f, l = float(r["grasp.friction_margin"]), float(r["task.load_margin"])
        margins = res.get("margins", {})  # no entry: all margins 0, the nominal problem
        assert (margins.get("friction", 0.0), margins.get("load", 0.0)) == (f, l)
        assert bool(margins) == (f > 0 or l > 0)
        rho[f, l] = float(r["rho"])
    assert rho[0.0, 0.1] == pytest.approx(1.1 * rho[0.0, 0.0], rel=1e-6)
    assert rho[0.2, 0.1] == pytest.approx(1.1 * rho[0.2, 0.0], rel=1e-6)
    assert rho[0.2, 0.0] > rho[0.0, 0.0]
