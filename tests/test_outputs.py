"""Output locations checked before any work; result folders replaced whole; write failures are one line."""

import errno
import json
import os
from pathlib import Path

import pytest

import rexfs.cli
import rexfs.jobs.search
import rexfs.result
from rexfs.cli import main

from helpers import one_error_line



@pytest.fixture
def case(square_case):
    return square_case


def test_out_that_is_a_file(case, tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("keep me")
    assert main(["run", str(case), "--out", str(f)]) == 2
    one_error_line(capsys, "--out", "is a file")
    assert f.read_text() == "keep me"


def test_out_under_a_file(case, tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("keep me")
    assert main(["run", str(case), "--out", str(f / "sub" / "dir")]) == 2
    one_error_line(capsys, "--out", "which is a file")


@pytest.mark.parametrize("where", ["/proc/rexfs-out", "/sys/rexfs-out", "/proc/self/rexfs"])
def test_out_in_pseudo_file_systems(case, capsys, where):
    assert main(["run", str(case), "--out", where]) == 2
    one_error_line(capsys, "--out")


def test_out_read_only(case, tmp_path, capsys, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if Path(p) == ro else real(p, mode, **kw))
    assert main(["run", str(case), "--out", str(ro / "res")]) == 2
    one_error_line(capsys, "--out", "not writable")
    assert list(ro.iterdir()) == []


def test_checked_before_any_work(case, tmp_path, capsys, monkeypatch):
    called = []
    monkeypatch.setattr(rexfs.jobs.search, "run_search", lambda *a, **k: called.append(1))
    f = tmp_path / "taken"
    f.write_text("")
    assert main(["run", str(case), "--out", str(f)]) == 2
    assert called == []


def test_evaluate_and_sweep_out_on_a_file(case, tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("keep me")
    assert main(["evaluate", str(case), "--contacts", "0,1,2", "--out", str(f)]) == 2
    one_error_line(capsys, "--out")
    assert main(["sweep", str(tmp_path / "sweep.toml"), "--out", str(f), "--quiet"]) == 2
    one_error_line(capsys, "--out")
    assert main(["run", str(case), str(case), "--out", str(f), "--quiet"]) == 2  # a batch
    one_error_line(capsys, "--out")
    assert f.read_text() == "keep me"


def test_folder_of_other_things_is_never_replaced(case, tmp_path, capsys):
    home = tmp_path / "home"
    (home / "docs").mkdir(parents=True)
    (home / "notes.txt").write_text("mine")
    assert main(["run", str(case), "--out", str(home)]) == 2
    one_error_line(capsys, "--out", "not a rexfs result folder")
    assert (home / "notes.txt").read_text() == "mine" and (home / "docs").is_dir()


def test_result_folder_replaced_as_a_whole(case, tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    assert (out / "certificate.json").exists()  # method fast writes one
    (out / "stale.png").write_text("old")
    assert main(["run", str(case), "--out", str(out), "--method", "exhaustive", "--quiet"]) == 0
    assert not (out / "certificate.json").exists() and not (out / "stale.png").exists()
    assert json.loads((out / "result.json").read_text())["method"] == "exhaustive"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


@pytest.mark.parametrize("target", ["result", "certificate"])
def test_disk_full_is_one_line_and_nothing_half_written(case, tmp_path, capsys, monkeypatch, target):
    out = tmp_path / "res"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real = rexfs.jobs.search.write_json_atomic

    def full(path, obj):
        if Path(path).stem == target:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, obj)

    for module in (rexfs.jobs.search, rexfs.result):  # certificate.json, result.json
        monkeypatch.setattr(module, "write_json_atomic", full)
    assert main(["run", str(case), "--out", str(out), "--method", "fast", "--quiet"]) == 2
    one_error_line(capsys, "--out", "No space left on device")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # the old result, untouched
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging left


def test_disk_full_on_a_new_folder_writes_nothing(case, tmp_path, capsys, monkeypatch):
    def full(path, obj):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(rexfs.jobs.search, "write_json_atomic", full)
    out = tmp_path / "new"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 2
    one_error_line(capsys, "--out")
    assert not out.exists() and not (tmp_path / "grasp.png").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_evaluate_out_staged(case, tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["evaluate", str(case), "--contacts", "0,1,2", "--out", str(out)]) == 0
    assert (out / "evaluation.json").exists()
    (out / "old.png").write_text("stale")
    assert main(["evaluate", str(case), "--contacts", "0,1,3", "--out", str(out)]) == 0
    assert not (out / "old.png").exists()
    assert json.loads((out / "evaluation.json").read_text())["contacts"] == [0, 1, 3]


@pytest.mark.parametrize("name", ["../../evil", "/tmp/evil-abs", ".hidden", "a/b"])
def test_single_run_name_never_leaves_the_output_root(case, tmp_path, capsys, monkeypatch, name):
    case.write_text(case.read_text().replace('name = "square"', f"name = {json.dumps(name)}"))
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(case), "--quiet"]) == 2
    one_error_line(capsys, "name")
    assert not (tmp_path / "results").exists() and not Path("/tmp/evil-abs").exists()
