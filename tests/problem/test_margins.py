"""Certified margins (rexfs.problem.margins): zero margins change nothing, the friction margin is the
nominal search at the worst mu, the load margin a scaling law, the normal tolerance's reduced cone
exact; the robust optimum is exhaustive search's on the robust problem; rexfs verify re-derives it."""

import json
import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from helpers import make_problem, write_square
from rexfs.cli import main
from rexfs.config.common import read_toml
from rexfs.config.search import load_config, parse_config
from rexfs.errors import InputError
from rexfs.problem.margins import Margins, robust
from rexfs.problem.resolved import load_resolved, problem_digest, resolved_files
from rexfs.search import solve
from rexfs.search.verify import verify_dir

EXAMPLE = Path(__file__).resolve().parents[2] / "configs" / "example_case1.toml"


def _example(**margins):
    doc = read_toml(EXAMPLE)
    for key, value in margins.items():
        doc["task" if key == "load_margin" else "grasp"][key] = value
    return parse_config(doc, source=str(EXAMPLE), base_dir=EXAMPLE.parent, name_default="example_case1")


@pytest.fixture(scope="module")
def nominal():
    cfg = _example()
    return cfg.problem, solve(cfg.problem, "fast")


def test_zero_margins_are_today(nominal):
    problem, res = nominal
    cfg = _example(friction_margin=0, load_margin=0, normal_tolerance_deg=0)
    assert cfg.problem is cfg.nominal and robust(problem, Margins()) is problem
    again = solve(cfg.problem, "fast")
    assert again.rho == res.rho and again.contacts == res.contacts
    assert problem_digest(cfg.problem) == problem_digest(problem)
    assert resolved_files(cfg) == resolved_files(_example())  # byte-identical config.toml, candidates.csv


def test_friction_margin_is_the_worst_mu(nominal):
    problem, _ = nominal
    cfg = _example(friction_margin=0.1)
    worst = solve(replace(problem, candidates=problem.candidates.with_mu(problem.candidates.mu * 0.9)), "fast")
    res = solve(cfg.problem, "fast")
    assert res.rho == pytest.approx(worst.rho, rel=1e-9) and res.contacts == worst.contacts
    assert cfg.nominal.candidates.mu.tolist() == problem.candidates.mu.tolist()  # the nominal one is kept


def test_load_margin_scales_rho(nominal):
    problem, base = nominal
    res = solve(_example(load_margin=0.05).problem, "fast")
    assert res.rho == pytest.approx(1.05 * base.rho, rel=1e-9) and res.contacts == base.contacts


def _angle(u, v):
    c = np.einsum("...i,...i->...", u, v) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))
    return np.arccos(np.clip(c, -1.0, 1.0))


def _within(rng, axis, angle, count):
    """``count`` unit vectors at angle ``<= angle`` (uniform in angle, random azimuth) from unit ``axis``."""
    t = rng.normal(size=(count, 3))
    t -= np.outer(t @ axis, axis)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    a = rng.uniform(0, angle, count)[:, None]
    return np.cos(a) * axis + np.sin(a) * t


def test_normal_tolerance_cone_is_exact():
    rng = np.random.default_rng(7)
    mu, tol_deg = 0.5, 8.0
    tol, alpha = math.radians(tol_deg), math.atan(mu)
    mu_eff = Margins(normal_tolerance_deg=tol_deg).effective_mu([mu])[0]
    assert math.atan(mu_eff) == pytest.approx(alpha - tol, rel=1e-12)
    n = np.array([0.0, 0.0, 1.0])
    axes = np.vstack([_within(rng, n, tol, 2000), [[math.sin(tol), 0.0, math.cos(tol)]]])
    forces = _within(rng, n, alpha - tol, 2000) * rng.uniform(0.1, 3.0, (2000, 1))
    # every force of the reduced cone lies in the cone of every axis within tol of n
    assert (_angle(forces[:, None, :], axes[None, :, :]) <= alpha + 1e-12).all()
    # a force just outside it leaves the cone of some axis within tol: the one tilted away from it
    beta = alpha - tol + 1e-3
    outside = np.array([-math.sin(beta), 0.0, math.cos(beta)])
    assert (_angle(outside[None, :], axes) > alpha).any()
    assert _angle(outside, axes[-1]) == pytest.approx(beta + tol, rel=1e-9)


def test_normal_tolerance_beyond_the_friction_angle_is_refused():
    with pytest.raises(InputError, match="exceeds the friction angle") as e:
        Margins(normal_tolerance_deg=20).effective_mu([0.3])
    assert e.value.field == "grasp.normal_tolerance_deg"
    assert Margins(normal_tolerance_deg=math.degrees(math.atan(0.3))).effective_mu([0.3])[0] == pytest.approx(0)


def test_normal_tolerance_refused_for_soft_fingers(rng):
    p = make_problem(rng, 8, 3, 2, contact="soft", torsional_mu=0.01)
    with pytest.raises(InputError, match="torsion axis moves with the normal") as e:
        robust(p, Margins(normal_tolerance_deg=2))
    assert e.value.field == "grasp.normal_tolerance_deg"
    soft = robust(p, Margins(friction=0.1))
    assert soft.contact.torsional_mu == pytest.approx(0.009) and np.allclose(soft.candidates.mu, 0.36)


@pytest.mark.parametrize("dim", [2, 3])
def test_robust_optimum_is_exhaustive(rng, dim):
    p = make_problem(rng, 9 if dim == 2 else 12, dim, 3, l=3, mu=0.8)
    r = robust(p, Margins(friction=0.1, load=0.05, normal_tolerance_deg=5))
    fast, ex = solve(r, "fast"), solve(r, "exhaustive")
    assert ex.rho is not None and ex.rho > solve(p, "exhaustive").rho
    assert fast.rho == pytest.approx(ex.rho, rel=1e-6) and fast.contacts == ex.contacts
    assert np.allclose(r.wrench_set.vertices, 1.05 * p.wrench_set.vertices)
    assert np.allclose(np.arctan(r.candidates.mu), np.arctan(0.72) - math.radians(5))


def test_config_bounds(tmp_path):
    cfg = write_square(tmp_path, config="""
        [candidates]
        file = "cands.csv"
        [task]
        vertices = [[0.1, 0.0, 0.02]]
        load_margin = -0.1
        [grasp]
        fingers = 3
        mu = 0.3
        friction_margin = 1.0
        normal_tolerance_deg = 90
        """)
    with pytest.raises(InputError) as e:
        load_config(cfg)
    for field in ("task.load_margin", "grasp.friction_margin", "grasp.normal_tolerance_deg"):
        assert field in str(e.value)


def test_verify_rederives_the_robust_problem(tmp_path):
    cfg = write_square(tmp_path, config="""
        name = "square"
        [candidates]
        file = "cands.csv"
        [task]
        vertices = [[0.1, 0.0, 0.02], [-0.1, 0.0, -0.02], [0.0, -0.2, 0.0]]
        load_margin = 0.05
        [grasp]
        fingers = 3
        mu = 0.3
        friction_margin = 0.1
        normal_tolerance_deg = 5
        [search]
        method = "fast"
        progress = false
        [output]
        plot = false
        """)
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "optimal" and doc["margins"]["friction"] == 0.1 and doc["margins"]["load"] == 0.05
    assert doc["margins"]["mu_effective"][0] == pytest.approx(math.tan(math.atan(0.27) - math.radians(5)))
    resolved = tomllib.loads((out / "config.toml").read_text())
    assert resolved["grasp"]["friction_margin"] == 0.1 and resolved["task"]["load_margin"] == 0.05
    assert "0.3," in (out / "candidates.csv").read_text()  # the nominal mu
    assert verify_dir(out).ok
    text = (out / "config.toml").read_text()
    forged = text.replace("friction_margin = 0.1", "friction_margin = 0.0").replace(
        "load_margin = 0.05", "load_margin = 0.0").replace("normal_tolerance_deg = 5.0", "normal_tolerance_deg = 0.0")
    assert forged != text
    (out / "config.toml").write_text(forged)
    rep = verify_dir(out)
    assert not rep.ok and "digest" in rep.problems[0]
    doc["problem"]["digest"] = problem_digest(load_resolved(out).problem)  # a careful forger
    (out / "result.json").write_text(json.dumps(doc))
    assert not verify_dir(out).ok
