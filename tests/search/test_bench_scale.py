"""scripts/bench_search.py --parts scale: issue 14's rows against fast-v1 (measurements stubbed; the
real ones are in results/bench_search.md)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

import bench_search  # noqa: E402


def fake(rho_v1=1.0, v1_status="optimal"):
    def measure(instance, method, limit, mesh=None, tree=None):
        status, rho = (v1_status, rho_v1) if method == bench_search.BASELINE else ("optimal", 1.0)
        wall = 8.0 if method == bench_search.BASELINE else 2.0
        wall = limit if status == "timeout" else wall  # as measure(): a run stopped at its limit
        out = {"status": status, "wall": wall, "search": wall * 0.9, "tuples": 10, "peak_mb": 100.0, "n": 5}
        return out if status == "timeout" else out | {"rho": rho, "contacts": [1, 2, 3]}
    return measure


def test_rows_are_measured_against_the_baseline_side_by_side(monkeypatch, tmp_path):
    monkeypatch.setattr(bench_search, "measure", fake())
    assert bench_search.main(["--parts", "scale", "--rows", "prism:5:7x3,mustard:4:1000", "--out", str(tmp_path)]) == 0
    md = (tmp_path / "bench_search.md").read_text()
    table = md[md.index("## Issue 14"):]
    assert "| prism | 7x3 | 5 | optimal | 1 | 2 | 1.8 | 8 | 4 |" in table
    assert "| mustard_bottle | 1000 | 4 | optimal |" in table and table.count("| yes |") == 2
    assert "--rows prism:5:7x3,mustard:4:1000" in md  # the command that made it


def test_a_baseline_past_its_limit_gives_a_lower_bound_of_the_ratio(monkeypatch, tmp_path):
    monkeypatch.setattr(bench_search, "measure", fake(v1_status="timeout"))
    assert bench_search.main(["--parts", "scale", "--rows", "prism:5:7x3", "--out", str(tmp_path)]) == 0
    assert "| > 300 | > 150 |" in (tmp_path / "bench_search.md").read_text()


def test_a_baseline_that_disagrees_fails_the_benchmark(monkeypatch, tmp_path):
    monkeypatch.setattr(bench_search, "measure", fake(rho_v1=1.5))
    with pytest.raises(SystemExit) as e:
        bench_search.main(["--parts", "scale", "--rows", "prism:5:7x3", "--out", str(tmp_path)])
    assert e.value.code == 1 and not list(tmp_path.iterdir())


def test_unknown_rows_are_refused_before_measuring(monkeypatch, capsys):
    monkeypatch.setattr(bench_search, "measure", lambda *a, **k: pytest.fail("measured"))
    for argv in (["--parts", "scale", "--rows", "prism:9:1x1"], ["--parts", "mesh", "--rows", "prism:5:7x3"]):
        with pytest.raises(SystemExit) as e:
            bench_search.main(argv)
        assert e.value.code == 2 and "--rows" in capsys.readouterr().err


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
    """A scale row (fast beside fast-v1) and the prism part's fast row of the same instance both stay:
    each table shows its own."""
    monkeypatch.setattr(bench_search, "measure", fake())
    assert bench_search.main(["--parts", "scale", "--rows", "prism:3:13x7", "--out", str(tmp_path / "a")]) == 0
    monkeypatch.setattr(bench_search, "measure", lambda inst, method, limit, mesh=None, tree=None: {
        "status": "optimal", "rho": 1.0, "contacts": [1, 2, 3], "wall": 5.0, "search": 4.5, "tuples": 10,
        "peak_mb": 100.0, "n": 429})
    assert bench_search.main(["--parts", "prism", "--quick", "--fast-only", "--reuse",
                              str(tmp_path / "a" / "bench_search.csv"), "--out", str(tmp_path / "b")]) == 0
    md = (tmp_path / "b" / "bench_search.md").read_text()
    main, scale = md.split("## Issue 14")
    assert "| prism | 13x7 | 429 | 3 | optimal | 1 | 5 |" in main  # the prism part's own run
    assert "| prism | 13x7 | 3 | optimal | 1 | 2 | 1.8 | 8 | 4 |" in scale  # the scale run, beside fast-v1
