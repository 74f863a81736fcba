"""Statics' limits on the simulated grasp (rexfs.physics.statics) and the survival held to them.

Statics is checked against cvxpy's own formulation (the forces in 3D, the tangential part of each
cone written as ``f - (f.n) n``); MuJoCo's survival factors are then held to statics: below its
friction factor, or above its load factor, no force MuJoCo can choose holds, so a survival reported
there is a slip the check missed (a 0.3 s slip threshold alone passed the mustard bottle's grasp at
3 % less friction than statics allows)."""

import cvxpy as cp
import numpy as np
import pytest
import trimesh

from rexfs import data, solve
from rexfs.config.search import parse_config
from rexfs.physics import check
from rexfs.physics.check import plan
from rexfs.physics.simulate import HOLD_SLIP, Simulator
from rexfs.physics.statics import friction_bound, load_bounds


def mustard():
    path = data.ycb_meshes() / "mustard_bottle.obj"
    doc = {"name": "mustard", "object": {"type": "mesh", "file": str(path)},
           "sampling": {"method": "uniform", "count": 150, "seed": 0, "margin": 0.003, "normal_smoothing": 0.005},
           "task": {"type": "gravity", "weight": [0.0, 0.0, -5.0], "region": "ball", "size": 0.01,
                    "com": trimesh.load(path, force="mesh").centroid.tolist()},
           "grasp": {"fingers": 3, "mu": 0.5}}
    cfg = parse_config(doc, source="test", base_dir=".")
    return cfg, solve(cfg.problem, "fast").contacts


@pytest.fixture(scope="module")
def grasp():
    cfg, contacts = mustard()
    return cfg, contacts, plan(cfg.problem, contacts, mesh=cfg.problem.geometry.to_trimesh())[0]


def reference(p, j, *, load=None, mu=None, push=1.0):
    """cvxpy: the least friction factor at ``load`` (``mu`` None) or the load interval at ``mu``."""
    m = len(p.points)
    f = cp.Variable((m, 3))
    s = cp.Variable(nonneg=True) if mu is None else mu
    lam = load if mu is None else cp.Variable()
    fn = p.normal_forces[j] * push
    cons = []
    for i in range(m):
        n = p.normals[i]
        cons += [-f[i] @ n == fn[i], cp.norm(f[i] + fn[i] * n) <= s * p.mu[i] * fn[i]]
    total = cp.sum(f, axis=0)
    moment = sum(cp.hstack([p.points[i][1] * f[i, 2] - p.points[i][2] * f[i, 1],
                            p.points[i][2] * f[i, 0] - p.points[i][0] * f[i, 2],
                            p.points[i][0] * f[i, 1] - p.points[i][1] * f[i, 0]]) for i in range(m))
    cons += [total + lam * p.vertices[j][:3] == 0, moment + lam * p.vertices[j][3:] == 0]
    if mu is None:
        cp.Problem(cp.Minimize(s), cons).solve(solver=cp.CLARABEL)
        return float(s.value)
    out = []
    for sense in (cp.Minimize, cp.Maximize):
        cp.Problem(sense(lam), cons).solve(solver=cp.CLARABEL)
        out.append(float(lam.value))
    return tuple(out)


def test_statics_agrees_with_an_independent_cvxpy_formulation(grasp):
    _, _, p = grasp
    assert p.condim == 3
    for j in (0, 3, 5):
        for load, push in ((1.0, 1.0), (1.1, 1.0), (0.8, 1.3)):
            assert friction_bound(p, j, load=load, push=push) == pytest.approx(
                reference(p, j, load=load, push=push), rel=1e-5, abs=1e-7)
        for mu, push in ((1.0, 1.0), (1.4, 0.9)):
            assert load_bounds(p, j, mu=mu, push=push) == pytest.approx(reference(p, j, mu=mu, push=push), rel=1e-5)
    # the certified optimum is friction-tight: statics allows no less friction and no more load
    assert max(friction_bound(p, j) for j in range(len(p.vertices))) == pytest.approx(1.0, abs=1e-6)
    assert min(load_bounds(p, j)[1] for j in range(len(p.vertices))) == pytest.approx(1.0, abs=1e-6)
    # more friction buys load, harder pushes buy friction
    assert load_bounds(p, 0, mu=1.2)[1] > 1.0 and friction_bound(p, 0, push=1.5) < 1.0


def test_a_contact_the_plan_does_not_press_counts_as_no_force_not_a_negative_one(grasp):
    """A contact the plan leaves unloaded, as a solver writes it (-1e-9 N), adds nothing: its cone is
    ``|t| <= 0``, not ``|t| <= s x (-1e-9)`` (which only s = 0 satisfies: statics once found no
    friction factor at all for the UR5 + Allegro mustard grasp that MuJoCo held)."""
    from dataclasses import replace

    _, _, p = grasp
    n = np.array([0.0, 0.0, 1.0])

    def extra(force):  # a fourth contact on top, pressing ``force`` (N, along -n) at every vertex
        f = np.concatenate([p.forces, np.broadcast_to(-force * n, (len(p.vertices), 1, 3))], axis=1)
        return replace(p, points=np.vstack([p.points, [0.0, 0.0, 0.5]]), normals=np.vstack([p.normals, n]),
                       mu=np.append(p.mu, 0.5), forces=f)

    nearly = extra(-1e-9)
    assert (nearly.normal_forces[:, -1] < 0).all()
    for j in range(len(p.vertices)):
        assert friction_bound(nearly, j) == pytest.approx(friction_bound(p, j), abs=1e-6)
        assert load_bounds(nearly, j) == pytest.approx(load_bounds(p, j), abs=1e-6)


def test_statics_of_a_frictionless_contact_model_is_a_balance_check(grasp):
    _, _, p = grasp
    from dataclasses import replace

    frictionless = replace(p, condim=1)
    assert friction_bound(frictionless, 0) == float("inf")  # these normals alone do not balance w_0
    assert load_bounds(frictionless, 0) is None


def test_survival_stays_within_statics_limits_and_the_creep_test_catches_a_slow_slip(grasp):
    cfg, contacts, p = grasp
    sim = Simulator(p)
    slow = sim.run(0, mu=0.99)
    assert slow.slip < HOLD_SLIP and not slow.held  # a slip the threshold alone passed: it still creeps
    assert slow.creep > 100 * sim.run(0).creep
    sv = check(cfg.problem, contacts, mesh=cfg.problem.geometry.to_trimesh(), scales=False, controls=False).survival
    st, res = sv["statics"], sv["resolution"]
    assert st["smallest_mu_factor"] == pytest.approx(1.0, abs=1e-6)
    assert st["smallest_mu_factor"] - res <= sv["smallest_mu_factor"] <= st["smallest_mu_factor"] + 2 * res
    assert st["largest_load_factor"] - 2 * res <= sv["largest_load_factor"] <= st["largest_load_factor"] + res


def test_a_soft_two_finger_grasp_survives_what_statics_allows_not_a_quarter_of_it():
    """Two soft fingers: the object twisting about the line through them moves neither contact point,
    so the creep test counts the turn about each normal (once it "held" at mu x 0.23, load x 2.6)."""
    box = [[1, 1, 1, 1, 1, 1], [-1, 1, -1, 1, -1, 1], [1, -1, -1, -1, 1, 1], [-1, -1, 1, 1, 1, -1]]
    doc = {"name": "prism", "object": {"type": "paper_prism"}, "sampling": {"cells": [5, 1]},
           "task": {"vertices": [[v * s for v, s in zip(r, [0.16] * 3 + [0.12] * 3)] for r in box]},
           "grasp": {"fingers": 2, "mu": 0.3, "contact": "soft", "torsional_mu": 0.01}}
    cfg = parse_config(doc, source="test", base_dir=".")
    contacts = solve(cfg.problem).contacts
    sv = check(cfg.problem, contacts, mesh=cfg.problem.geometry.to_trimesh(), scales=False, controls=False).survival
    assert plan(cfg.problem, contacts)[0].condim == 4
    st, res = sv["statics"], sv["resolution"]
    assert st["smallest_mu_factor"] == pytest.approx(1.0, abs=1e-6)
    assert st["largest_load_factor"] == pytest.approx(1.0, abs=1e-6)
    assert abs(sv["smallest_mu_factor"] - st["smallest_mu_factor"]) <= res
    assert abs(sv["largest_load_factor"] - st["largest_load_factor"]) <= res
