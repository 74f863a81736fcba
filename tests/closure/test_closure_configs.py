"""Every bundled closure config runs through the CLI and its result passes the independent check."""

import json
from pathlib import Path

import pytest

from rexfs.cli import main

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = sorted((ROOT / "configs" / "closure").glob("*.toml"))


@pytest.mark.parametrize("cfg", CONFIGS, ids=[c.stem for c in CONFIGS])
def test_closure_config(cfg, tmp_path):
    assert main(["run", str(cfg), "--out", str(tmp_path), "--quiet"]) == 0
    doc = json.loads((tmp_path / "result.json").read_text())
    assert doc["job"] == "closure"
    if "infeasible" in cfg.stem:
        assert doc["status"] == "infeasible"
        return
    assert doc["status"] == "feasible", doc["attempts"]
    for key in ("contact_points", "contact_normals", "mu", "forces"):
        assert doc[key] is not None
    chk = doc["check"]
    assert chk["passed"] and chk["origin_inside"] and chk["q1_linearized"] > 0
    assert chk["surface_residual"] < 1e-6
    assert (tmp_path / "closure.png").exists()


def test_closure_bad_field(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('job = "closure"\n[closure]\nshape = "sphere"\nradius = -1\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 2
    assert "closure.radius" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
