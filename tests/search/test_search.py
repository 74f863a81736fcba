"""Searches against each other and against physical identities."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rexfs import Candidates, ContactModel, GraspProblem, evaluate, solve
from rexfs import wrench_set as ws
from rexfs.geometry import paper_case1, paper_prism

from helpers import make_problem

CASES = [(2, 12, 2), (2, 12, 3), (2, 14, 3), (3, 9, 2), (3, 10, 3), (3, 9, 4)]


@pytest.mark.parametrize("dim,n,m", CASES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paper_equals_exhaustive(dim, n, m, seed):
    rng = np.random.default_rng(100 * seed + 10 * dim + m)
    # two point contacts cannot resist a moment about their common line: no force closure in 3D
    p = make_problem(rng, n, dim, m, l=4, mu=rng.uniform(0.2, 0.8), origin_inside=not (dim == 3 and m == 2))
    ex = solve(p, "exhaustive")
    pa = solve(p, "paper")
    assert pa.status == ex.status
    if ex.status == "optimal":
        assert pa.rho == pytest.approx(ex.rho, rel=1e-6)
        assert pa.contacts == ex.contacts
        assert pa.counters["socp"] <= ex.counters["socp"]
        # the reported forces realise rho at the worst vertex
        assert np.linalg.norm(pa.evaluation.worst_forces, axis=1).max() == pytest.approx(pa.rho, rel=1e-5)


@pytest.mark.parametrize("dim,n,m", [(2, 12, 3), (3, 9, 3)])
def test_modified_bounds_its_contacts_from_above(dim, n, m):
    rng = np.random.default_rng(7 + dim)
    p = make_problem(rng, n + 1, dim, m, l=4, mu=0.6)
    ex = solve(p, "exhaustive")
    assert ex.status == "optimal"
    mo = solve(p, "modified")
    assert mo.status == "optimal"
    assert mo.extra["rho_is_upper_bound"]
    assert mo.rho >= mo.extra["rho_socp"] * (1 - 1e-6)  # upper bound of its own contacts' rho
    assert mo.extra["rho_socp"] >= ex.rho * (1 - 1e-6)  # and those cannot beat the optimum
    assert mo.counters["socp"] == 0


def test_modified_refuses_the_total_criterion():
    """Its LPs bound the largest force only: criterion "total" is an input error naming the field."""
    from rexfs.errors import InputError

    p = make_problem(np.random.default_rng(8), 10, 2, 3, l=4, mu=0.6)
    with pytest.raises(InputError, match="criterion") as err:
        solve(p, "modified", criterion="total")
    assert err.value.field == "criterion"


def _case1_small(mu=0.3, every=3):
    obj, c = paper_case1(mu)
    c = c.subset(np.arange(0, c.n, every))
    return obj, c, ws.paper_planar(obj.measure, obj.gamma)


def test_frame_invariance_2d():
    """A rigid move of the object and W_R changes nothing (the certified search; the paper method's
    own invariance is the 3D test below)."""
    obj, c, W = _case1_small()
    base = solve(GraspProblem(c, W, 3), "fast")
    th = 0.7
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    t = np.array([3.0, -1.5])
    moved = solve(GraspProblem(c.transformed(R, t), W.transformed(R, t), 3), "fast")
    assert moved.rho == pytest.approx(base.rho, rel=1e-6)
    assert moved.contacts == base.contacts


def test_frame_invariance_3d(rng):
    p = make_problem(rng, 10, 3, 3, l=4, mu=0.6)
    base = solve(p, "exhaustive")
    assert base.status == "optimal"
    R = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    t = np.array([0.5, 2.0, -1.0])
    q = GraspProblem(p.candidates.transformed(R, t), p.wrench_set.transformed(R, t), 3, p.contact)
    moved = solve(q, "paper")
    assert moved.rho == pytest.approx(base.rho, rel=1e-6)
    assert moved.contacts == base.contacts


def test_moment_origin_is_physical(rng):
    """Re-expressing W_R's moments about another point changes nothing physical."""
    p = make_problem(rng, 10, 3, 3, l=4, mu=0.6)
    a = solve(p, "exhaustive")
    assert a.status == "optimal"
    q = GraspProblem(p.candidates, p.wrench_set.with_origin([0.3, -0.2, 0.5]), 3, p.contact)
    b = solve(q, "exhaustive")
    assert b.rho == pytest.approx(a.rho, rel=1e-6) and b.contacts == a.contacts


@pytest.mark.parametrize("k", [0.5, 3.0])
def test_rho_scales_linearly_with_wrench_set(k):
    obj, c, W = _case1_small()
    a = solve(GraspProblem(c, W, 2), "paper")
    b = solve(GraspProblem(c, W.scaled(k), 2), "paper")
    assert b.rho == pytest.approx(k * a.rho, rel=1e-6)
    assert b.contacts == a.contacts


def test_rho_monotone_in_friction_and_fingers():
    """Table I trends: rho never increases with mu or with the number of fingers."""
    rho = {}
    for mu in (0.1, 0.3, 0.5):
        obj, c, W = _case1_small(mu, every=4)
        for m in (2, 3):
            rho[mu, m] = solve(GraspProblem(c, W, m), "paper").rho
    for m in (2, 3):
        assert rho[0.1, m] >= rho[0.3, m] * (1 - 1e-6) >= rho[0.5, m] * (1 - 2e-6)
    for mu in (0.1, 0.3, 0.5):
        assert rho[mu, 2] >= rho[mu, 3] * (1 - 1e-6)
    assert rho[0.1, 2] > rho[0.5, 3]


def test_contact_model_ordering(rng):
    """Frictionless >= point contact >= soft finger (each model's cone contains the previous one)."""
    p = make_problem(rng, 10, 3, 3, l=4, mu=0.6)
    point = solve(p, "exhaustive")
    assert point.status == "optimal"
    soft = solve(GraspProblem(p.candidates, p.wrench_set, 3, ContactModel("soft", 0.05, 8)), "exhaustive")
    assert soft.rho <= point.rho * (1 + 1e-6)
    # soft finger: paper agrees with exhaustive too
    assert solve(GraspProblem(p.candidates, p.wrench_set, 3, ContactModel("soft", 0.05, 8)), "paper").rho == \
        pytest.approx(soft.rho, rel=1e-6)


def test_infeasible_instance_reports_infeasible():
    """Two frictionless fingers cannot resist a wrench set around the origin."""
    obj, c, W = _case1_small()
    p = GraspProblem(c, W, 2, ContactModel("frictionless"))
    for method in ("paper", "exhaustive"):
        r = solve(p, method)
        assert r.status == "infeasible" and r.rho is None and r.contacts == ()


def test_equilibrium_grasp_single_wrench():
    """W_R of one wrench (origin outside): an equilibrium grasp. Gravity on a square held from the
    sides by two fingers needs friction: rho = |F| / (2 cos(atan mu)) when each finger's force lies
    on its cone boundary, i.e. |f| = (F/2) / sin(atan mu) for vertical support."""
    mu = 0.5
    pts = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    nrm = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    c = Candidates(pts, nrm, mu)
    W = ws.gravity([0.0, -1.0], [0.0, 0.0])  # weight 1 N downward at the centre
    r = solve(GraspProblem(c, W, 2), "exhaustive")
    # best: push up from the bottom (|f| = 1) beats two side fingers ((1/2)/sin(atan 0.5) = 1.118)
    assert r.rho == pytest.approx(1.0, rel=1e-6)
    side = evaluate(GraspProblem(c, W, 2), [0, 1])
    assert side.rho == pytest.approx(0.5 / np.sin(np.arctan(mu)), rel=1e-6)


def test_numerical_failure_is_not_infeasible(monkeypatch):
    """A solver failure is reported as such, never counted as infeasible."""
    from rexfs.solvers import clarabel_conic
    from rexfs.solvers.status import NUMERICAL_FAILURE

    obj, c, W = _case1_small(every=6)
    p = GraspProblem(c, W, 2)
    real = clarabel_conic.ClarabelTemplate.solve

    def flaky(self):
        sol = real(self)
        sol.status, sol.value, sol.raw_status = NUMERICAL_FAILURE, np.nan, "MaxIterations"
        return sol

    monkeypatch.setattr(clarabel_conic.ClarabelTemplate, "solve", flaky)
    r = solve(p, "exhaustive")
    assert r.status == "numerical_failure"
    assert r.status != "infeasible"


@pytest.mark.parametrize("cells", [(3, 1), (4, 2)])
def test_paper_prism_coarse_paper_equals_exhaustive(cells):
    """The paper's algorithm against exhaustive search on the coarsest prism; on the next sampling
    (C(36, 3) = 7140 combinations) against the certified search (the paper method alone takes ~25 s)."""
    obj, c = paper_prism(*cells)
    W = ws.paper_box(obj.measure, obj.gamma)
    p = GraspProblem(c, W, 3)
    pa = solve(p, "paper" if cells == (3, 1) else "fast")
    assert pa.status == "optimal"
    if cells == (3, 1):
        ex = solve(p, "exhaustive")
        assert pa.rho == pytest.approx(ex.rho, rel=1e-6) and pa.contacts == ex.contacts
    # one contact per side face (labels 0, 1, 2), as in the paper's Fig. 10 and 12
    assert sorted(c.labels[list(pa.contacts)].tolist()) == [0, 1, 2]


def test_paper_prism_published_values():
    """REFS section IV-B: rho = 0.688 at the optimum, 0.718 at the face projections of the origin."""
    obj, c = paper_prism()
    assert c.n == 429
    W = ws.paper_box(obj.measure, obj.gamma)
    p = GraspProblem(c, W, 3)
    want = np.array([[0.3590, -4 / 3, 0], [2 / 3, 2 / 3, 0], [-4 / 3, 0.3590, 0]])
    idx = [int(np.argmin(np.linalg.norm(c.points - q, axis=1))) for q in want]
    assert np.abs(c.points[idx] - want).max() < 1e-4
    ev = evaluate(p, idx)
    assert ev.rho == pytest.approx(0.688, abs=1e-3)
    proj = np.array([[0, -4 / 3, 0], [2 / 3, 2 / 3, 0], [-4 / 3, 0, 0]])
    q = GraspProblem(Candidates(proj, c.normals[idx], 0.3), W, 3)
    assert evaluate(q, [0, 1, 2]).rho == pytest.approx(0.718, abs=1e-3)
