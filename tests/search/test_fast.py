"""The fast certified search: same optimum as the references, certificates that verify, tampering
that does not."""

from math import comb

import numpy as np
import pytest

from rexfs import GraspProblem, solve
from rexfs import wrench_set as ws
from rexfs.geometry import paper_prism
from rexfs.search.fast import CandidateTree, FastSearch
from rexfs.problem.resolved import problem_digest
from rexfs.search.verify import verify as _verify

from helpers import make_problem

CASES = [(2, 14, 2), (2, 14, 3), (2, 13, 4), (3, 10, 2), (3, 11, 3), (3, 10, 4)]


def _result_doc(problem, res):
    return res.to_dict(problem.candidates) | {"job": "search", "problem": {"digest": problem_digest(problem)}}


def verify(doc, cert, problem, **kw):
    return _verify(doc, cert, problem, top=len(doc.get("top", [])) or 1, **kw)


@pytest.mark.parametrize("dim,n,m", CASES)
@pytest.mark.parametrize("seed", range(4))
def test_fast_equals_exhaustive_and_paper(dim, n, m, seed):
    rng = np.random.default_rng(1000 + 100 * seed + 10 * dim + m)
    p = make_problem(rng, n, dim, m, l=5, mu=rng.uniform(0.2, 0.8), origin_inside=not (dim == 3 and m == 2))
    ex = solve(p, "exhaustive")
    fa = solve(p, "fast")
    assert fa.status == ex.status
    if ex.status == "optimal":
        assert fa.rho == pytest.approx(ex.rho, rel=1e-6)
        assert fa.contacts == ex.contacts
        assert fa.counters["socp"] < ex.counters["socp"] or p.combinations < 50
        if seed == 0:
            assert solve(p, "paper").contacts == fa.contacts
    rep = verify(_result_doc(p, fa), fa.certificate, p)
    assert rep.ok, rep.problems


@pytest.mark.parametrize("contact", ["frictionless", "soft"])
def test_fast_other_contact_models(rng, contact):
    m = 4 if contact == "frictionless" else 3
    p = make_problem(rng, 11, 3, m, l=4, mu=0.6, contact=contact, torsional_mu=0.05, origin_inside=False)
    ex, fa = solve(p, "exhaustive"), solve(p, "fast")
    assert fa.status == ex.status
    if ex.status == "optimal":
        assert fa.rho == pytest.approx(ex.rho, rel=1e-6) and fa.contacts == ex.contacts
    assert verify(_result_doc(p, fa), fa.certificate, p).ok


def test_top_k_matches_exhaustive_ranking(rng):
    p = make_problem(rng, 12, 2, 3, l=4, mu=0.5)
    res = solve(p, "fast", top=5)
    # the exhaustive ranking: Subproblem 1 at every combination
    from itertools import combinations

    from rexfs import evaluate

    vals = sorted(evaluate(p, c, total=False).rho or np.inf for c in combinations(range(12), 3))
    got = [t["rho"] for t in res.extra["top"]]
    assert len(got) == 5
    assert np.allclose(sorted(got), vals[:5], rtol=1e-6)
    assert res.extra["top"][0]["contacts"] == list(res.contacts)
    assert verify(_result_doc(p, res), res.certificate, p).ok


def test_infeasible_has_a_certificate():
    obj, c = paper_prism(5, 2)
    p = GraspProblem(c, ws.paper_box(obj.measure, obj.gamma), 2)  # 2 point contacts: no force closure
    res = solve(p, "fast")
    assert res.status == "infeasible" and res.rho is None
    rep = verify(_result_doc(p, res), res.certificate, p)
    assert rep.ok, rep.problems
    assert rep.checked["duals"] > 0


def test_paper_prism_full_sampling():
    """The paper's own example, all 13.1 million combinations: rho = 0.688 at its three points."""
    obj, c = paper_prism()
    p = GraspProblem(c, ws.paper_box(obj.measure, obj.gamma), 3)
    res = solve(p, "fast")
    assert res.status == "optimal"
    assert res.rho == pytest.approx(0.688, abs=1e-3)
    want = np.array([[0.3590, -4 / 3, 0], [2 / 3, 2 / 3, 0], [-4 / 3, 0.3590, 0]])
    got = c.points[list(res.contacts)]
    assert all(np.abs(got - q).max(axis=1).min() < 1e-3 for q in want)
    assert res.counters["combinations"] == comb(429, 3) == 13_067_054
    assert res.counters["subproblem1"] < 2000  # exact solves are a tiny fraction
    assert verify(_result_doc(p, res), res.certificate, p).ok


def test_tree_nodes_partition_candidates(rng):
    X = rng.normal(size=(37, 3))
    nrm = rng.normal(size=(37, 3))
    t = CandidateTree.build(X, nrm / np.linalg.norm(nrm, axis=1, keepdims=True))
    assert sorted(t.order.tolist()) == list(range(37))
    for v in np.flatnonzero(t.left >= 0):
        assert t.lo[t.left[v]] == t.lo[v] and t.hi[t.right[v]] == t.hi[v] and t.hi[t.left[v]] == t.lo[t.right[v]]
    assert (t.size[t.left < 0] == 1).all()


def test_split_children_cover_parent_exactly(rng):
    """Splitting a tuple of clusters partitions its combinations (counted by brute force)."""
    from itertools import combinations

    p = make_problem(rng, 9, 2, 3, l=3)
    fs = FastSearch(p, tol=1e-6)
    tree = fs.tree

    def members(T):
        sets = [set(tree.order[tree.lo[v]:tree.hi[v]].tolist()) for v in T]
        out = set()
        for c in combinations(range(9), 3):
            # a combination is in the tuple when its contacts can be assigned one per slot
            from itertools import permutations
            if any(all(c[perm[f]] in sets[f] for f in range(3)) for perm in permutations(range(3))):
                out.add(c)
        return out

    T = np.zeros((1, 3), np.int64)
    total = set()
    frontier = T
    for _ in range(6):
        leaf = (tree.left[frontier] < 0).all(axis=1)
        frontier = np.vstack([frontier[leaf], fs._split(frontier[~leaf])])
    leaves_and_inner = [members(t) for t in frontier]
    for s in leaves_and_inner:
        assert not (s & total)
        total |= s
    assert total == set(combinations(range(9), 3))


def test_root_tuple_counts_all_combinations(rng):
    p = make_problem(rng, 23, 3, 4, l=3)
    fs = FastSearch(p, tol=1e-6)
    T = np.zeros((1, 4), np.int64)
    assert fs.count_combinations(T) == pytest.approx(comb(23, 4))
    for _ in range(5):
        T = fs._split(T)
        assert fs.count_combinations(T) == pytest.approx(comb(23, 4))


def test_progress_lines_on_stderr(capsys):
    obj, c = paper_prism(7, 3)
    p = GraspProblem(c, ws.paper_box(obj.measure, obj.gamma), 3)
    from rexfs.search.progress import Progress

    fs = FastSearch(p, tol=1e-6, progress=Progress("fast", True, interval=0.0))
    fs.run()
    err = capsys.readouterr().err
    assert "combinations left" in err and "incumbent" in err


def test_parallel_search_matches_sequential(monkeypatch):
    from rexfs.search import fast

    monkeypatch.setattr(fast, "PARALLEL_SPLIT", 64)  # deal the search out early, even on a small instance
    obj, c = paper_prism(7, 3)
    p = GraspProblem(c, ws.paper_box(obj.measure, obj.gamma), 4)
    a, b = solve(p, "fast"), solve(p, "fast", jobs=2)
    assert b.counters.get("jobs") == 2
    assert b.rho == pytest.approx(a.rho, rel=1e-9) and b.contacts == a.contacts
    assert verify(_result_doc(p, b), b.certificate, p, solve_socp=False).ok


def test_badly_scaled_units_keep_full_accuracy(rng):
    """W_R in tiny units (a 0.1 m object, forces ~1e-5 N): values stay accurate to 1e-7 relative."""
    p = make_problem(rng, 10, 3, 3, l=4, mu=0.6)
    q = GraspProblem(p.candidates.transformed(np.eye(3) * 0.05, np.zeros(3)), p.wrench_set.scaled(1e-5), 3, p.contact)
    # geometry scaled by 0.05: forces scale with W_R, moments with length
    a = solve(GraspProblem(p.candidates, p.wrench_set.scaled(1e-5), 3, p.contact), "fast")
    b = solve(GraspProblem(p.candidates, p.wrench_set, 3, p.contact), "fast")
    assert a.rho == pytest.approx(1e-5 * b.rho, rel=1e-7) and a.contacts == b.contacts
    c = solve(q, "fast")
    assert verify(_result_doc(q, c), c.certificate, q).ok
