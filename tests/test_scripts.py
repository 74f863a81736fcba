"""The scripts' output policy (scripts/_outputs.py) and bench_search's failure rule: a script writes
into a temporary folder unless told, into results/ only with the README command's settings, and a
failed benchmark exits non-zero without writing its table."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import _outputs  # noqa: E402
import bench_search  # noqa: E402
import hand_physics  # noqa: E402
import table1  # noqa: E402


def test_default_output_is_a_fresh_temporary_folder(capsys):
    out = _outputs.output_dir("x.py", None, _outputs.RESULTS, canonical=False)
    assert out.is_dir() and not list(out.iterdir()) and ROOT not in out.parents
    assert str(out) in capsys.readouterr().err
    out.rmdir()


def test_results_only_for_the_canonical_run(tmp_path, capsys):
    results = _outputs.RESULTS
    assert _outputs.output_dir("x.py", str(results), results, canonical=True) == results.resolve()
    with pytest.raises(SystemExit) as e:
        _outputs.output_dir("x.py", str(results), results, canonical=False, settings="--quick")
    assert e.value.code == 2 and "--quick" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:  # another script's part of results/
        _outputs.output_dir("x.py", str(results / "paper"), results, canonical=True)
    assert e.value.code == 2
    assert _outputs.output_dir("x.py", str(tmp_path / "mine"), results, canonical=False) == tmp_path / "mine"


def test_quick_benchmark_refuses_the_committed_table_before_measuring(monkeypatch):
    monkeypatch.setattr(bench_search, "measure", lambda *a, **k: pytest.fail("measured before checking --out"))
    for argv in (["--quick", "--out", "results"], ["--parts", "mesh", "--out", str(ROOT / "results")]):
        with pytest.raises(SystemExit) as e:
            bench_search.main(argv)
        assert e.value.code == 2


def test_table1_with_another_method_refuses_the_committed_table(monkeypatch):
    monkeypatch.setattr(table1, "solve", lambda *a, **k: pytest.fail("solved before checking --out"))
    with pytest.raises(SystemExit) as e:
        table1.main(["--method", "fast", "--out", "results"])
    assert e.value.code == 2


def test_hand_physics_rows_named_by_only_refuse_the_committed_table_and_unknown_rows(monkeypatch, capsys):
    monkeypatch.setattr(hand_physics, "pipeline", lambda *a, **k: pytest.fail("ran before checking its arguments"))
    for argv in (["--only", "banana:1", "--out", "results"], ["--only", "banana:7"], ["--only", "teapot"]):
        with pytest.raises(SystemExit) as e:
            hand_physics.main(argv)
        assert e.value.code == 2
    assert "teapot" in capsys.readouterr().err


def _row(method, status, rho=1.0, contacts=(1, 2)):
    return {"object": "prism", "size": "4x2", "fingers": 3, "method": method, "status": status, "rho": rho,
            "contacts": list(contacts), "wall": 1.0}


def test_bench_failures_crashed_rows_and_disagreements():
    ok = [_row("fast", "optimal"), _row("paper", "optimal"), _row("exhaustive", "timeout", None)]
    assert bench_search.failures(ok) == []
    crashed = [_row("fast", "crashed (1)", None)]
    assert bench_search.failures(crashed) and "crashed" in bench_search.failures(crashed)[0]
    differ = [_row("fast", "optimal"), _row("exhaustive", "optimal", 1.0, (1, 3))]
    assert "differs from fast" in bench_search.failures(differ)[0]


def test_failed_benchmark_writes_nothing(monkeypatch, tmp_path):
    """Every measurement crashes (as the mesh rows did with a mesh path outside the repository):
    exit 1, no table (it used to exit 0 and write "crashed (1)" rows)."""
    monkeypatch.setattr(bench_search, "measure", lambda *a, **k: {"status": "crashed (1)", "wall": 0.0})
    with pytest.raises(SystemExit) as e:
        bench_search.main(["--quick", "--parts", "mesh", "--out", str(tmp_path)])
    assert e.value.code == 1 and not list(tmp_path.iterdir())
