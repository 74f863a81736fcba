"""Hostile output locations and inputs, second battery: an empty --out, --out a symbolic link, a report
under a file or on a read-only file system, a mesh with a NaN vertex, a huge sampling count or sweep
grid, a rerun that skips everything. Each ends in one line and exit 2 (or says what it did), never a
traceback, a staging folder left behind, or minutes of work."""

import errno
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

import rexfs.io
import rexfs.jobs.search
import rexfs.result
from rexfs.cli import main
from rexfs.config.common import MAX_SAMPLED_COUNT
from rexfs.config.sweep import MAX_RUNS

from helpers import one_error_line

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "configs" / "example_case1.toml"



@pytest.fixture
def case(square_case):
    return square_case


def hidden(folder: Path) -> list[str]:
    """Staging leftovers: the hidden entries of ``folder`` (``.x.tmp-*``, ``.x.old-*``)."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# -------------------------------------------------------------------------------------------------
# --out ''


@pytest.mark.parametrize("argv", [
    ["run", "{case}", "--out", ""],
    ["run", "{case}", "{case}", "--out", "", "--quiet"],
    ["sweep", "{sweep}", "--out", ""],
    ["evaluate", "{case}", "--contacts", "0,1,2", "--out", ""],
    ["report", "{tmp}", "--out", ""],
    ["run", "{case}", "--out", "   "],
])
def test_empty_out_is_refused(case, tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = [a.format(case=case, sweep=tmp_path / "sweep.toml", tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    one_error_line(capsys, "--out", "empty")
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no results/ in the current folder


@pytest.mark.parametrize("argv,label", [(["report", ""], "DIR"), (["run", ""], "CONFIG"),
                                        (["simulate", ""], "DIR"), (["verify", ""], "DIR")])
def test_empty_path_arguments_are_refused(tmp_path, capsys, monkeypatch, argv, label):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    one_error_line(capsys, label, "empty")
    assert list(tmp_path.iterdir()) == []


# -------------------------------------------------------------------------------------------------
# --out a symbolic link


def test_out_symlink_to_a_result_folder_replaces_the_target_and_leaves_no_staging(case, tmp_path, capsys):
    res = tmp_path / "res"
    assert main(["run", str(case), "--out", str(res), "--quiet"]) == 0
    (res / "stale.png").write_text("old")
    link = tmp_path / "link"
    link.symlink_to(res)
    assert main(["run", str(case), "--out", str(link), "--method", "exhaustive", "--quiet"]) == 0
    assert link.is_symlink() and link.resolve() == res.resolve()  # the link kept, its target replaced
    assert json.loads((res / "result.json").read_text())["method"] == "exhaustive"
    assert not (res / "stale.png").exists()
    assert hidden(tmp_path) == []


def test_out_symlink_after_a_failed_or_interrupted_run_leaves_no_staging(case, tmp_path, capsys, monkeypatch):
    res = tmp_path / "res"
    assert main(["run", str(case), "--out", str(res), "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in res.iterdir()}
    link = tmp_path / "link"
    link.symlink_to(res)

    def full(path, obj):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    with monkeypatch.context() as m:  # a failed write
        for module in (rexfs.jobs.search, rexfs.result):
            m.setattr(module, "write_json_atomic", full)
        assert main(["run", str(case), "--out", str(link), "--quiet"]) == 2
    one_error_line(capsys, "--out", "No space left")
    with monkeypatch.context() as m:  # a second Ctrl-C in the middle of the run
        m.setattr(rexfs.jobs.search, "write_run", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
        assert main(["run", str(case), "--out", str(link), "--quiet"]) == 130
    assert {p.name: p.read_bytes() for p in res.iterdir()} == before
    assert link.is_symlink() and hidden(tmp_path) == []


def test_dangling_out_symlink_writes_at_its_target(case, tmp_path, capsys):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "target")
    assert main(["run", str(case), "--out", str(link), "--quiet"]) == 0
    assert (tmp_path / "target" / "result.json").exists() and link.is_symlink()
    assert hidden(tmp_path) == []


def test_a_sweep_into_a_symlinked_out(case, tmp_path, capsys):
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    assert main(["sweep", str(tmp_path / "sweep.toml"), "--out", str(tmp_path / "link"), "--quiet", "--jobs", "1"]) == 0
    assert len(list((tmp_path / "real").glob("sweep-*/result.json"))) == 2
    assert not [n for n in hidden(tmp_path / "real") if ".tmp-" in n or ".old-" in n]


# -------------------------------------------------------------------------------------------------
# rexfs report / simulate: under a file, on a read-only file system


def test_report_out_under_a_regular_file(case, tmp_path, capsys):
    assert main(["run", str(case), "--out", str(tmp_path / "runs" / "a"), "--quiet"]) == 0
    f = tmp_path / "f.txt"
    f.write_text("keep me")
    assert main(["report", str(tmp_path / "runs"), "--out", str(f / "x")]) == 2
    one_error_line(capsys, "--out", "which is a file")
    assert f.read_text() == "keep me"


def _read_only(monkeypatch, folder: Path):
    """Every os.replace into ``folder`` fails as on a read-only file system (root ignores chmod)."""
    real = os.replace

    def replace(src, dst, *a, **k):
        if Path(dst).resolve().is_relative_to(folder.resolve()):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(src))
        return real(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", replace)


def test_report_on_a_read_only_file_system_is_one_line_naming_the_file(case, tmp_path, capsys, monkeypatch):
    runs = tmp_path / "runs"
    assert main(["run", str(case), "--out", str(runs / "a"), "--quiet"]) == 0
    _read_only(monkeypatch, runs)
    assert main(["report", str(runs)]) == 2
    line = one_error_line(capsys, "Read-only file system", str(runs / "report.csv"))
    assert ".tmp" not in line  # the file the user would look for, not the temporary one
    assert not (runs / "report.csv").exists() and hidden(runs) == []


def test_simulate_write_failure_is_one_line_naming_the_file(case, tmp_path, capsys, monkeypatch):
    import rexfs.physics

    run = tmp_path / "run"
    assert main(["run", str(case), "--out", str(run), "--quiet"]) == 0

    def simulate_dir(d, **kwargs):  # the physics check's own writer, without the minute of MuJoCo
        rexfs.io.write_json_atomic(Path(d) / "physics.json", {"status": "held"})

    monkeypatch.setattr(rexfs.physics, "simulate_dir", simulate_dir)
    _read_only(monkeypatch, run)
    assert main(["simulate", str(run)]) == 2
    one_error_line(capsys, "Read-only file system", str(run / "physics.json"))


def test_report_and_simulate_on_a_real_read_only_mount(case, tmp_path):
    """A real read-only bind mount in a mount namespace (util-linux's unshare, as root: what CI runs as)."""
    assert shutil.which("unshare"), "needs unshare(1) (util-linux) for a read-only bind mount"
    runs = tmp_path / "runs"
    assert main(["run", str(case), "--out", str(runs / "a"), "--quiet"]) == 0
    rexfs_cli = f"{sys.executable} -m rexfs.cli"
    script = (f"mount --bind {runs} {runs} && mount -o remount,bind,ro {runs} || exit 99; "
              f"{rexfs_cli} report {runs}; echo rc=$?; {rexfs_cli} simulate {runs / 'a'}; echo rc=$?")
    p = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, timeout=60)
    assert p.returncode != 99 and "unshare failed" not in p.stderr, f"no read-only mount namespace: {p.stderr}"
    assert p.stdout.split() == ["rc=2", "rc=2"], (p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 2 and "Traceback" not in p.stderr and "internal error" not in p.stderr
    assert all("read-only file system" in line for line in lines), lines


# -------------------------------------------------------------------------------------------------
# inputs: a NaN vertex, a huge sampling, a huge grid


CUBE = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
CUBE_FACES = [(1, 3, 2), (1, 4, 3), (5, 6, 7), (5, 7, 8), (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6), (3, 4, 8),
              (3, 8, 7), (4, 1, 5), (4, 5, 8)]
MESH_CONFIG = """
name = "cube"
[object]
type = "mesh"
file = "cube.obj"
[sampling]
count = 30
[task]
type = "gravity"
weight = [0, 0, -1]
[grasp]
fingers = 3
mu = 0.5
"""


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_mesh_with_a_non_finite_vertex_is_refused(tmp_path, capsys, bad):
    verts = [" ".join(map(str, v)) for v in CUBE]
    verts[7] = f"{bad} 1 1"
    (tmp_path / "cube.obj").write_text("".join(f"v {v}\n" for v in verts) + "".join(f"f {a} {b} {c}\n"
                                                                                  for a, b, c in CUBE_FACES))
    (tmp_path / "c.toml").write_text(MESH_CONFIG)
    assert main(["run", str(tmp_path / "c.toml"), "--out", str(tmp_path / "out")]) == 2
    one_error_line(capsys, "object.file", "non-finite", "cube.obj")
    assert not (tmp_path / "out").exists()


def test_the_same_mesh_without_the_nan_still_runs(tmp_path, capsys):
    (tmp_path / "cube.obj").write_text("".join("v %s %s %s\n" % v for v in CUBE) + "".join(
        f"f {a} {b} {c}\n" for a, b, c in CUBE_FACES))
    (tmp_path / "c.toml").write_text(MESH_CONFIG + "[output]\nplot = false\n")
    assert main(["run", str(tmp_path / "c.toml"), "--out", str(tmp_path / "out"), "--quiet"]) == 0


@pytest.mark.parametrize("count", [MAX_SAMPLED_COUNT + 1, 1_000_000])
def test_a_huge_sampling_count_is_refused_up_front(tmp_path, capsys, count):
    cfg = CASE1.read_text().replace('type = "paper_case1"', f'type = "paper_case1"\n[sampling]\ncount = {count}')
    (tmp_path / "big.toml").write_text(cfg)
    t0 = time.monotonic()
    assert main(["run", str(tmp_path / "big.toml"), "--timeout", "20", "--out", str(tmp_path / "out")]) == 2
    assert time.monotonic() - t0 < 5  # before any sampling
    one_error_line(capsys, "sampling.count", f"{MAX_SAMPLED_COUNT:,}")
    assert not (tmp_path / "out").exists()


def test_a_huge_sweep_grid_is_refused_with_its_count(case, tmp_path, capsys):
    keys = ["grasp.mu", "grasp.fingers", "search.tol", "search.top", "grasp.torsional_mu", "search.method"]
    grid = "\n".join(f'"{k}" = {list(range(1, 11))}' for k in keys)  # 10^6 points
    (tmp_path / "big.sweep.toml").write_text(f'base = "case.toml"\n[grid]\n{grid}\n')
    t0 = time.monotonic()
    assert main(["sweep", str(tmp_path / "big.sweep.toml"), "--out", str(tmp_path / "out")]) == 2
    assert time.monotonic() - t0 < 5
    one_error_line(capsys, "grid", "1,000,000 runs", f"{MAX_RUNS:,}")
    assert not (tmp_path / "out").exists()


def test_a_sweep_of_cases_times_grid_counts_the_cases(case, tmp_path, capsys):
    cases = "".join(f'[[cases]]\n"grasp.mu" = {0.2 + i * 1e-4}\n' for i in range(MAX_RUNS // 2 + 1))
    (tmp_path / "c.sweep.toml").write_text(f'base = "case.toml"\n[grid]\n"grasp.fingers" = [2, 3]\n{cases}')
    assert main(["sweep", str(tmp_path / "c.sweep.toml"), "--out", str(tmp_path / "out")]) == 2
    one_error_line(capsys, "grid", f"{2 * (MAX_RUNS // 2 + 1):,} runs")


# -------------------------------------------------------------------------------------------------
# a rerun that skips everything says so; --rerun redoes it


def test_rerunning_a_finished_sweep_says_what_it_skipped_and_rerun_redoes_it(case, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["sweep", str(tmp_path / "sweep.toml"), "--out", str(out), "--jobs", "1"]
    assert main(argv) == 0
    capsys.readouterr()
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/result.json")}
    assert len(stamps) == 2
    assert main(argv + ["--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "skipped 2 of 2 run(s)" in err[0] and "--rerun" in err[0], err
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/result.json")} == stamps
    assert main(argv + ["--quiet", "--rerun"]) == 0
    assert "skipped" not in capsys.readouterr().err
    assert all(p.stat().st_mtime_ns != t for p, t in stamps.items())  # every run done again
    assert hidden(out) == [".index.lock"]
