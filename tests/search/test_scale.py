"""Scale invariance (rexfs.problem.scaling): the same answer whatever the units, no hidden absolute caps;
W_R = {0}; tolerances whose results verify."""

import numpy as np
import pytest

from rexfs import Candidates, GraspProblem, solve
from rexfs import wrench_set as ws
from rexfs.geometry import paper_case1
from rexfs.problem.resolved import problem_digest
from rexfs.search.verify import verify

from helpers import make_problem

SCALES = [1e-9, 1e-4, 1.0, 1e4, 1e9]


def scaled(p, s_pos, s_w):
    c = p.candidates
    return GraspProblem(Candidates(c.points * s_pos, c.normals, c.mu), p.wrench_set.scaled(s_w), p.fingers,
                        p.contact)


def certified(p, res, **kw):
    doc = res.to_dict(p.candidates) | {"job": "search", "problem": {"digest": problem_digest(p)}}
    return verify(doc, res.certificate, p, **kw)


@pytest.mark.parametrize("dim,m", [(2, 3), (3, 3), (3, 2)])
@pytest.mark.parametrize("s_pos", SCALES)
@pytest.mark.parametrize("s_w", [1e-9, 1.0, 1e9])
def test_fast_equals_exhaustive_at_every_scale(dim, m, s_pos, s_w):
    """Positions and wrenches scaled independently (not a unit change: moment arms change), from
    1e-9 to 1e9: fast and exhaustive agree and the certificate verifies."""
    rng = np.random.default_rng(7 + dim + 10 * m)
    p = scaled(make_problem(rng, 9, dim, m, l=3, mu=0.5, origin_inside=m > 2), s_pos, s_w)
    ex, fa = solve(p, "exhaustive"), solve(p, "fast")
    assert fa.status == ex.status
    if ex.status == "optimal":
        assert fa.contacts == ex.contacts
        assert fa.rho == pytest.approx(ex.rho, rel=1e-6)
    rep = certified(p, fa)
    assert rep.ok, rep.problems


@pytest.mark.parametrize("k", [1e-9, 1e-3, 1e3, 1e9])
def test_unit_change_scales_rho_exactly(k):
    """A change of units: lengths x k, moments x k, forces x 1 -> the same rho and contacts; forces
    x k -> rho x k."""
    rng = np.random.default_rng(3)
    p = make_problem(rng, 10, 3, 3, l=4, mu=0.5)
    base = solve(p, "fast")
    V = p.wrench_set.vertices * np.array([1, 1, 1, k, k, k])
    q = GraspProblem(Candidates(p.candidates.points * k, p.candidates.normals, p.candidates.mu),
                     ws.from_vertices(V), 3, p.contact)
    r = solve(q, "fast")
    assert r.contacts == base.contacts and r.rho == pytest.approx(base.rho, rel=1e-7)
    f = solve(GraspProblem(p.candidates, p.wrench_set.scaled(k), 3, p.contact), "fast")
    assert f.contacts == base.contacts and f.rho == pytest.approx(k * base.rho, rel=1e-7)


def test_tiny_case1_is_feasible_not_infeasible():
    """The reported case: the 2D case-1 candidates scaled by 1e-8 (moments unchanged) need
    rho ~ 1e6 -- a large answer, not a proof of infeasibility."""
    obj, c = paper_case1(0.3)
    c = c.subset(np.arange(0, c.n, 4))
    W = ws.paper_planar(obj.measure, obj.gamma)
    p = GraspProblem(Candidates(c.points * 1e-8, c.normals, c.mu), W, 3)
    ex, fa = solve(p, "exhaustive"), solve(p, "fast")
    assert ex.status == fa.status == "optimal"
    assert fa.contacts == ex.contacts and fa.rho == pytest.approx(ex.rho, rel=1e-6)
    assert fa.rho > 1e5
    assert certified(p, fa).ok


@pytest.mark.parametrize("method", ["fast", "exhaustive", "paper", "paper_sp2", "modified"])
def test_zero_wrench_set_every_method_agrees(method):
    rng = np.random.default_rng(5)
    p0 = make_problem(rng, 8, 3, 3, l=2)
    p = GraspProblem(p0.candidates, ws.from_vertices(np.zeros((1, 6))), 3, p0.contact)
    r = solve(p, method)
    assert r.status == "optimal" and r.rho == 0.0 and r.contacts == (0, 1, 2)
    if method == "fast":
        assert certified(p, r).ok
        top = solve(p, "fast", top=4)
        assert [t["contacts"] for t in top.extra["top"]] == [[0, 1, 2], [0, 1, 3], [0, 1, 4], [0, 1, 5]]
        assert certified(p, top, top=4).ok


@pytest.mark.parametrize("tol", [1e-7, 1e-4, 1e-2])
def test_every_accepted_tolerance_verifies(tol):
    rng = np.random.default_rng(11)
    p = make_problem(rng, 12, 2, 3, l=4, mu=0.4)
    r = solve(p, "fast", tol=tol)
    ex = solve(p, "exhaustive")
    assert r.rho <= ex.rho * (1 + tol)
    assert certified(p, r, tol=tol).ok


def test_top_k_ties_follow_the_index_order():
    """Exactly tied combinations (a symmetric object) are ranked by their index tuples, whatever
    the worker count."""
    # a regular octagon: rotations map combinations onto each other, so many values tie exactly
    t = np.arange(8) * np.pi / 4
    P = np.column_stack([np.cos(t), np.sin(t)])
    c = Candidates(P, P, 0.4)
    W = ws.from_vertices([[0.1, 0, 0], [-0.1, 0, 0], [0, 0.1, 0], [0, -0.1, 0]])
    p = GraspProblem(c, W, 3)
    a = solve(p, "fast", top=6)
    b = solve(p, "fast", top=6, jobs=2)
    ranks = [tuple(e["contacts"]) for e in a.extra["top"]]
    assert ranks == [tuple(e["contacts"]) for e in b.extra["top"]]
    vals = [e["rho"] for e in a.extra["top"]]
    for k in range(1, len(ranks)):  # within a tie, index order (rank 1 is the total-force winner)
        if k > 1 and abs(vals[k] - vals[k - 1]) <= 1e-6 * vals[k]:
            assert ranks[k] > ranks[k - 1]
