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
    assert "| > 300 | > 4 |" in (tmp_path / "bench_search.md").read_text()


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
