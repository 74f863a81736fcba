"""The command line: result files, the paper's numbers, and one-line errors for bad input."""

import json
from pathlib import Path

import numpy as np
import pytest

import rexfs
from rexfs.cli import main
from rexfs.config.search import load_config

ROOT = Path(__file__).resolve().parents[1]

from helpers import SQUARE_CONFIG as BASE, SQUARE_CSV, write_square as write_case


def test_run_writes_result_and_plot(tmp_path, capsys):
    cfg = write_case(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out)]) == 0
    doc = json.loads((out / "result.json").read_text())
    for key in ("status", "rho", "contacts", "contact_points", "contact_normals", "rho_per_vertex",
                "worst_forces", "counters", "timings", "config", "rexfs_version"):
        assert key in doc
    assert doc["status"] == "optimal"
    assert doc["contacts"] == sorted(doc["contacts"])
    assert len(doc["rho_per_vertex"]) == 3
    assert max(doc["rho_per_vertex"]) == pytest.approx(doc["rho"])
    pts = np.loadtxt(tmp_path / "cands.csv", delimiter=",", skiprows=1)
    assert np.allclose(doc["contact_points"], pts[doc["contacts"], :2])  # 0-based rows, file order
    assert doc["counters"]["socp"] > 0 and doc["counters"]["combinations"] == 20
    assert (out / "grasp.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert doc["rexfs_version"] == rexfs.__version__
    # the API gives the same answer
    r = rexfs.solve(load_config(cfg).problem)
    assert r.rho == pytest.approx(doc["rho"]) and list(r.contacts) == doc["contacts"]


def test_infeasible_exits_zero(tmp_path):
    cfg = write_case(tmp_path, BASE.replace('mu = 0.3', 'mu = 0.0\ncontact = "frictionless"')
                     .replace("fingers = 3", "fingers = 2"))
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out)]) == 0
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "infeasible" and doc["rho"] is None and doc["contacts"] == []


def test_evaluate_paper_prism(capsys):
    cfg = ROOT / "configs" / "paper_prism3d.toml"
    assert main(["evaluate", str(cfg), "--points", "0.3590,-1.333333,0;0.666667,0.666667,0;-1.333333,0.3590,0"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["rho"] == pytest.approx(0.688, abs=1e-3)
    # the same grasp by candidate index
    idx = ",".join(map(str, doc["nearest_candidates"]))
    assert main(["evaluate", str(cfg), "--contacts", idx]) == 0
    assert json.loads(capsys.readouterr().out)["rho"] == pytest.approx(0.688, abs=1e-3)
    assert main(["evaluate", str(cfg), "--points", "0,-1.333333,0;0.666667,0.666667,0;-1.333333,0,0"]) == 0
    assert json.loads(capsys.readouterr().out)["rho"] == pytest.approx(0.718, abs=1e-3)


BAD = [
    ("unknown top key", lambda s: s + "\nspeed = 3\n", None, "speed"),
    ("unknown grasp key", lambda s: s.replace("mu = 0.3", "mu = 0.3\nfriction = 1"), None, "grasp.friction"),
    ("missing file", lambda s: s.replace("cands.csv", "nope.csv"), None, "candidates.file"),
    ("nan in csv", None, SQUARE_CSV.replace("1,0.5,1,0", "1,nan,1,0"), "y"),
    ("zero normal", None, SQUARE_CSV.replace("0,1,0,1", "0,1,0,0"), "normal"),
    ("negative mu", lambda s: s.replace("mu = 0.3", "mu = -0.1"), None, "grasp.mu"),
    ("too many fingers", lambda s: s.replace("fingers = 3", "fingers = 7"), None, "grasp.fingers"),
    ("vertex dimension", lambda s: s.replace("[0.0, -0.2, 0.0]", "[0.0, -0.2, 0.0, 1.0]"), None, "task.vertices"),
    ("nan vertex", lambda s: s.replace("[0.0, -0.2, 0.0]", "[nan, -0.2, 0.0]"), None, "task.vertices"),
    ("bad method", lambda s: s.replace('method = "auto"', 'method = "fastest"'), None, "search.method"),
    ("bad toml", lambda s: s + "\n[grasp\n", None, None),
    ("fingers not int", lambda s: s.replace("fingers = 3", "fingers = 2.5"), None, "grasp.fingers"),
]


@pytest.mark.parametrize("label,edit,csv,field", BAD, ids=[b[0] for b in BAD])
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, label, edit, csv, field):
    cfg = write_case(tmp_path, edit(BASE) if edit else BASE, csv or SQUARE_CSV)
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("rexfs: error:")
    assert "case.toml" in err
    if field:
        assert field in err
    assert not out.exists()  # nothing partial is written


def test_unreadable_mesh(tmp_path, capsys):
    (tmp_path / "broken.stl").write_bytes(b"this is not a mesh\x00\x01")
    cfg = tmp_path / "m.toml"
    cfg.write_text('[object]\ntype = "mesh"\nfile = "broken.stl"\n[grasp]\nfingers = 3\nmu = 0.5\n')
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "m.toml" in err and "object.file" in err
    assert not out.exists()


def test_bundled_configs_load():
    from rexfs.config.common import read_toml
    from rexfs.experiments.runner import expand_sweep
    from rexfs.jobs import job_of

    for cfg in sorted((ROOT / "configs").rglob("*.toml")):
        if cfg.name.endswith(".sweep.toml"):
            for spec in expand_sweep(cfg)[1]:
                job_of(spec.document).parse(spec.document, str(cfg.parent / "base.toml"), cfg.parent)
        else:
            doc = read_toml(cfg)
            job_of(doc, str(cfg)).parse(doc, str(cfg), cfg.parent)
