"""Polishing the discrete optimum on the faces: never worse, verified by exact SOCPs."""

import json
from pathlib import Path

import numpy as np
import pytest

from rexfs import Candidates, GraspProblem, evaluate, solve
from rexfs import wrench_set as ws
from rexfs.cli import main
from rexfs.geometry import paper_prism
from rexfs.refine.polish import polish

ROOT = Path(__file__).resolve().parents[2]


def _prism(cells):
    obj, c = paper_prism(*cells)
    return GraspProblem(c, ws.paper_box(obj.measure, obj.gamma), 3)


def test_coarse_sampling_polishes_to_the_fine_optimum():
    """From n = 105 and from n = 429 the contacts slide to the same continuous optimum, below the
    fine sampling's discrete rho; the returned rho is the exact Subproblem 1 value at the points."""
    out = {}
    for cells in ((7, 3), (13, 7)):
        p = _prism(cells)
        r = solve(p, "fast")
        pr = polish(p, r.contacts)
        assert pr.status == "improved" and pr.rho < r.rho
        c = p.candidates
        idx = list(pr.contacts)
        # points stay on their faces: same plane as the original contact (outward normal fixed)
        assert np.allclose(((pr.points - c.points[idx]) * c.normals[idx]).sum(1), 0, atol=1e-9)
        moved = Candidates(pr.points, c.normals[idx], c.mu[idx])
        assert evaluate(GraspProblem(moved, p.wrench_set, 3), [0, 1, 2]).rho == pytest.approx(pr.rho, rel=1e-9)
        out[cells] = pr
    assert out[(7, 3)].rho == pytest.approx(out[(13, 7)].rho, rel=1e-4)
    assert out[(7, 3)].rho < 0.6881  # below the fine sampling's discrete optimum
    assert np.allclose(out[(7, 3)].points, out[(13, 7)].points, atol=1e-3)


def test_bmi_engine_polish_descends_toward_the_same_optimum():
    """method = "bmi" (Algorithm 1 rounds): a few rounds already lower rho well below the discrete
    value, toward the SCP optimum 0.66529; the returned rho is exact at the returned points."""
    p = _prism((7, 3))
    r = solve(p, "fast")
    pb = polish(p, r.contacts, method="bmi", max_steps=6)
    assert pb.status == "improved" and pb.rho < r.rho - 0.015 and pb.rho > 0.6652
    assert "BMI engine" in pb.to_dict()["method"]
    c = p.candidates
    idx = list(pb.contacts)
    moved = Candidates(pb.points, c.normals[idx], c.mu[idx])
    assert evaluate(GraspProblem(moved, p.wrench_set, 3), [0, 1, 2]).rho == pytest.approx(pb.rho, rel=1e-9)
    with pytest.raises(ValueError):
        polish(p, r.contacts, method="newton")


def test_polish_never_worse_on_a_box():
    obj, c = paper_prism(4, 2)
    p = GraspProblem(c, ws.paper_box(obj.measure, obj.gamma), 4)
    r = solve(p, "fast")
    pr = polish(p, r.contacts, max_steps=10)
    assert pr.rho <= r.rho * (1 + 1e-12)


def test_refine_block_in_result_json(tmp_path):
    assert main(["run", str(ROOT / "configs" / "paper_prism3d_refined.toml"), "--out", str(tmp_path),
                 "--quiet"]) == 0
    doc = json.loads((tmp_path / "result.json").read_text())
    ref = doc["refined"]
    assert ref["rho"] < doc["rho"] and ref["rho_discrete"] == pytest.approx(doc["rho"])
    assert (tmp_path / "refined.png").exists()


def test_polishing_runs_on_the_robust_problem(tmp_path):
    """With a friction margin the polished grasp is certified for mu (1 - margin): its points, evaluated
    independently as candidates of friction mu x 0.9, need exactly the reported rho (and more than the
    same points at the nominal mu)."""
    from rexfs import load_problem

    cfg = tmp_path / "refined_margin.toml"
    text = (ROOT / "configs" / "paper_prism3d_refined.toml").read_text()
    cfg.write_text(text.replace("mu = 0.3", "mu = 0.3\nfriction_margin = 0.1"))
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    doc = json.loads((tmp_path / "out" / "result.json").read_text())
    ref = doc["refined"]
    assert ref["rho_discrete"] == pytest.approx(doc["rho"]) and ref["rho"] <= doc["rho"]
    nominal = load_problem(ROOT / "configs" / "paper_prism3d_refined.toml")
    pts, nrm = np.array(ref["contact_points"]), np.array(ref["contact_normals"])

    def rho_at(mu):
        cands = Candidates(pts, nrm, np.full(len(pts), mu))
        return evaluate(GraspProblem(cands, nominal.wrench_set, 3), [0, 1, 2]).rho

    assert rho_at(0.3 * 0.9) == pytest.approx(ref["rho"], rel=1e-6)
    assert rho_at(0.3) < ref["rho"] * (1 - 1e-3)
