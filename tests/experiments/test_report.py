"""``rexfs report`` on tiny sweeps of every job kind: each kind's table has the fields its runs have,
no column is empty, and the plots appear where the runs vary what they plot."""

from __future__ import annotations

import csv
from pathlib import Path

from rexfs.cli import main
from rexfs.experiments.runner import run_sweep
from rexfs.jobs import JOBS

ROOT = Path(__file__).resolve().parents[2]

SEARCH = """name = "sq"
[object]
type = "paper_case1"
[sampling]
count = 24
corner_margin = 0.1
[task]
type = "paper_planar"
[grasp]
fingers = 2
mu = 0.3
[search]
progress = false
[output]
plot = false
"""

CLOSURE = """job = "closure"
name = "sph"
[closure]
shape = "sphere"
contacts = 3
[output]
plot = false
"""

# two targets: one inside the reach, one far beyond it; split over two runs
REACH = """job = "reach"
name = "two"
[reach]
targets = [[0.5, -0.2, 0.4], [1.6, 0.0, 0.4]]
parts = 2
nonlinear_starts = 2
[output]
plot = false
"""


def _sweep(tmp_path: Path, name: str, base: str, grid: str) -> Path:
    d = tmp_path / name
    d.mkdir()
    (d / "base.toml").write_text(base)
    (d / "sweep.toml").write_text(f'base = "base.toml"\nname = "{name}"\n[grid]\n{grid}\n')
    out = tmp_path / f"{name}_out"
    rows = run_sweep(d / "sweep.toml", out, jobs=1, quiet=True)
    assert all(r["status"] not in ("error", "timeout") for r in rows), rows
    return out


def _report(out: Path) -> tuple[str, list[dict]]:
    assert main(["report", str(out)]) == 0
    with open(out / "report.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return (out / "report.md").read_text(), rows


def _no_empty_column(rows: list[dict]):
    assert rows
    for col in rows[0]:
        assert any(r[col] != "" for r in rows), f"column {col} is empty"


def test_report_search_runs(tmp_path):
    out = _sweep(tmp_path, "search", SEARCH, '"grasp.mu" = [0.3, 0.5]\n"sampling.count" = [16, 24]')
    md, rows = _report(out)
    assert "4 runs: 4 search." in md and md.count("| optimal |") == 4
    assert {r["job"] for r in rows} == {"search"} and len(rows) == 4
    assert all(float(r["rho"]) > 0 and r["socp"] and r["fingers"] == "2" for r in rows)
    assert {"field:grasp.mu", "field:sampling.count"} <= set(rows[0])
    _no_empty_column(rows)
    for png in ("rho_vs_mu.png", "time_vs_candidates.png", "n_s2_vs_candidates.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"


def test_report_closure_runs(tmp_path):
    out = _sweep(tmp_path, "closure", CLOSURE, '"closure.contacts" = [3, 4]')
    md, rows = _report(out)
    assert "2 runs: 2 closure." in md and "## closure (2)" in md
    assert [r["status"] for r in rows] == ["feasible", "feasible"]
    assert sorted(r["contacts"] for r in rows) == ["3", "4"]
    assert all(int(r["sdp_calls"]) >= 1 and float(r["q1"]) > 0 and r["check_passed"] == "True" for r in rows)
    assert "rho" not in rows[0] and "socp" not in rows[0]  # no search columns for closure runs
    _no_empty_column(rows)
    assert (out / "closure_sdp_calls.png").read_bytes()[:4] == b"\x89PNG"
    assert not (out / "rho_vs_mu.png").exists()


def test_report_reach_runs(tmp_path):
    """Reach runs were reported as "0 runs"; now: the outcome counts, SDP calls and times per run."""
    out = _sweep(tmp_path, "reach", REACH, '"reach.part" = [0, 1]')
    md, rows = _report(out)
    assert "2 runs: 2 reach." in md
    by_targets = sorted((r["reachable"], r["unreachable"], r["contradictions"]) for r in rows)
    assert by_targets == [("0", "1", "0"), ("1", "0", "0")]
    assert sorted(r["status"] for r in rows) == ["reachable", "unreachable"]  # one target per part
    assert all(int(r["sdp_calls"]) >= 1 and float(r["mean_time_s"]) > 0 for r in rows)
    _no_empty_column(rows)
    assert (out / "reach_map.png").read_bytes()[:4] == b"\x89PNG"  # the parts merged into one map


def test_report_grasp_run_and_mixed_kinds(tmp_path):
    """A grasp run (the cylinder with mu = 0.01: no combination holds it, so no robot work) next to a
    reach run: one table per kind, each with its own columns; the CSV has the union, no column empty."""
    text = (ROOT / "configs/robot/cylinder_grasp.toml").read_text()
    text = text.replace("count = 240", "count = 60").replace("\nmu = 0.5", "\nmu = 0.01")
    out = _sweep(tmp_path, "grasp", text + "\n[output]\nplot = false\n", '"pipeline.top" = [2]')
    reach_cfg = tmp_path / "one.toml"
    reach_cfg.write_text(REACH.replace("parts = 2\n", ""))
    assert main(["run", str(reach_cfg), "--out", str(out / "single_reach"), "--quiet"]) == 0
    md, rows = _report(out)
    assert "2 runs: 1 reach, 1 grasp." in md
    assert "## grasp (1)" in md and "## reach (1)" in md
    grasp = next(r for r in rows if r["job"] == "grasp")
    assert grasp["status"] == "infeasible" and grasp["rejected"] == "0" and grasp["search_status"] == "infeasible"
    reach = next(r for r in rows if r["job"] == "reach")
    assert reach["targets"] == "2" and reach["reachable"] == "1" and reach["folder"] == "single_reach"
    _no_empty_column(rows)
    grasp_header = md.split("## grasp (1)")[1].splitlines()[2]
    assert "| rejected |" in grasp_header and "| search_status |" in grasp_header and "| rho |" not in grasp_header
    assert "targets" not in grasp_header  # the reach columns stay in the reach table


def test_report_failed_runs_and_every_kind_registered(tmp_path):
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "error.json").write_text('{"status": "error", "message": "boom"}')
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "result.json").write_text("[1, 2]")  # a damaged run: reported as such, no traceback
    md, rows = _report(tmp_path)
    assert "2 runs: 1 search, 1 failed." in md
    assert {"folder": "bad", "job": "failed", "status": "error", "message": "boom"} in rows
    assert {"folder": "junk", "job": "search", "status": "error", "message": "unreadable result.json"} in rows
    assert set(JOBS) == {"search", "closure", "reach", "grasp"}
