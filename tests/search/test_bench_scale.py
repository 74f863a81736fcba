"""scripts/bench_search.py --parts scale: the scale rows, ``fast`` against the previous search (``fast`` of the
``--before`` checkout), measured side by side (measurements stubbed; the real ones are in
results/bench_search.md)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

import bench_search  # noqa: E402


BEFORE = str(ROOT)  # a checkout with a rexfs package (the measurements are stubbed: any will do)
SCALE = ["--parts", "scale", "--before", BEFORE]


def fake(rho_before=1.0, before_status="optimal", calls=None):
    """measure(): this checkout's fast at 2 s; the --before checkout's (``tree``) at 8 s, ``before_status``."""
    def measure(instance, method, limit, mesh=None, tree=None):
        if calls is not None:
            calls.append((method, tree))
        status, rho = (before_status, rho_before) if tree is not None else ("optimal", 1.0)
        wall = 8.0 if tree is not None else 2.0
        wall = limit if status == "timeout" else wall  # as measure(): a run stopped at its limit
        out = {"status": status, "wall": wall, "search": wall * 0.9, "tuples": 10, "peak_mb": 100.0, "n": 5}
        return out if status == "timeout" else out | {"rho": rho, "contacts": [1, 2, 3]}
    return measure


def test_rows_are_measured_against_the_previous_search_side_by_side(monkeypatch, tmp_path):
    calls = []
    monkeypatch.setattr(bench_search, "measure", fake(calls=calls))
    argv = [*SCALE, "--rows", "prism:5:7x3,mustard:4:1000", "--out", str(tmp_path)]
    assert bench_search.main(argv) == 0
    md = (tmp_path / "bench_search.md").read_text()
    table = md[md.index(bench_search.SCALE_HEADING):]
    assert "| prism | 7x3 | 5 | optimal | 1 | 2 | 1.8 | 8 | 4 |" in table
    assert "| mustard_bottle | 1000 | 4 | optimal |" in table and table.count("| yes |") == 2
    assert "--rows prism:5:7x3,mustard:4:1000" in md  # the command that made it
    # the baseline is method fast of the --before checkout, this checkout's fast measured with its own rexfs
    assert {m for m, _ in calls} == {"fast"} and {t for _, t in calls} == {None, str(ROOT.resolve())}
    assert not (tmp_path / "before_after.md").exists()  # the scale part alone: no run measured twice


def test_a_baseline_past_its_limit_gives_a_lower_bound_of_the_ratio(monkeypatch, tmp_path):
    monkeypatch.setattr(bench_search, "measure", fake(before_status="timeout"))
    assert bench_search.main([*SCALE, "--rows", "prism:5:7x3", "--out", str(tmp_path)]) == 0
    assert "| > 300 | > 150 |" in (tmp_path / "bench_search.md").read_text()


def test_a_baseline_that_disagrees_fails_the_benchmark(monkeypatch, tmp_path):
    monkeypatch.setattr(bench_search, "measure", fake(rho_before=1.5))
    with pytest.raises(SystemExit) as e:
        bench_search.main([*SCALE, "--rows", "prism:5:7x3", "--out", str(tmp_path)])
    assert e.value.code == 1 and not list(tmp_path.iterdir())


def test_unknown_rows_are_refused_before_measuring(monkeypatch, capsys):
    monkeypatch.setattr(bench_search, "measure", lambda *a, **k: pytest.fail("measured"))
    for argv in ([*SCALE, "--rows", "prism:9:1x1"], ["--parts", "mesh", "--rows", "prism:5:7x3"]):
        with pytest.raises(SystemExit) as e:
            bench_search.main(argv)
        assert e.value.code == 2 and "--rows" in capsys.readouterr().err


def test_the_scale_part_needs_an_older_checkout(monkeypatch, capsys):
    monkeypatch.setattr(bench_search, "measure", lambda *a, **k: pytest.fail("measured"))
    with pytest.raises(SystemExit) as e:
        bench_search.main(["--parts", "scale", "--rows", "prism:5:7x3"])
    assert e.value.code == 2 and "--before" in capsys.readouterr().err


def test_the_committed_scale_table_has_the_heading_the_script_writes():
    """results/bench_search.md's scale section, measured when the previous search was method fast-v1
    (since removed), carries the heading the script writes and says what its baseline was."""
    md = (ROOT / "results" / "bench_search.md").read_text()
    assert md.count(bench_search.SCALE_HEADING) == 1
    scale = md.split(bench_search.SCALE_HEADING)[1]
    assert "fast-v1" in scale and "since removed" in scale


def test_fast_only_keeps_the_reused_references_and_measures_fast_anew(monkeypatch, tmp_path):
    """--fast-only: paper/exhaustive rows come from --reuse, fast rows are measured (old ones replaced)."""
    old = tmp_path / "old"
    monkeypatch.setattr(bench_search, "measure", lambda inst, method, limit, mesh=None, tree=None: {
        "status": "optimal", "rho": 1.0, "contacts": [1, 2, 3], "wall": 9.0 if method == "fast" else 50.0,
        "search": 9.0, "tuples": 10, "peak_mb": 100.0, "n": 36})
    assert bench_search.main(["--parts", "prism", "--quick", "--out", str(old)]) == 0
    monkeypatch.setattr(bench_search, "measure", lambda inst, method, limit, mesh=None, tree=None: (
        pytest.fail(f"measured {method}") if method != "fast" else {
            "status": "optimal", "rho": 1.0, "contacts": [1, 2, 3], "wall": 2.0, "search": 1.8, "tuples": 10,
            "peak_mb": 100.0, "n": 36}))
    new = tmp_path / "new"
    assert bench_search.main(["--parts", "prism", "--quick", "--fast-only", "--reuse", str(old / "bench_search.csv"),
                              "--out", str(new)]) == 0
    md = (new / "bench_search.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| prism | 4x2 | 36 | 3 |"))
    assert "| 2 |" in row and "| 50 | 50 | 25 | 25 |" in row  # fast anew; the references and their ratios kept
    assert "ratios to fast compare two runs" in md


def test_scale_rows_stay_beside_the_parts_own_rows_of_the_same_instance(monkeypatch, tmp_path):
    """A scale row (fast beside the previous search) and the prism part's fast row of the same instance both
    stay: each table shows its own."""
    monkeypatch.setattr(bench_search, "measure", fake())
    assert bench_search.main([*SCALE, "--rows", "prism:3:13x7", "--out", str(tmp_path / "a")]) == 0
    monkeypatch.setattr(bench_search, "measure", lambda inst, method, limit, mesh=None, tree=None: {
        "status": "optimal", "rho": 1.0, "contacts": [1, 2, 3], "wall": 5.0, "search": 4.5, "tuples": 10,
        "peak_mb": 100.0, "n": 429})
    assert bench_search.main(["--parts", "prism", "--quick", "--fast-only", "--reuse",
                              str(tmp_path / "a" / "bench_search.csv"), "--out", str(tmp_path / "b")]) == 0
    md = (tmp_path / "b" / "bench_search.md").read_text()
    main, scale = md.split(bench_search.SCALE_HEADING)
    assert "| prism | 13x7 | 429 | 3 | optimal | 1 | 5 |" in main  # the prism part's own run
    assert "| prism | 13x7 | 3 | optimal | 1 | 2 | 1.8 | 8 | 4 |" in scale  # the scale run, beside the previous one
