"""Subproblem 2 against an independent cvxpy formulation; LP bounds sandwich the SOCP."""

import cvxpy as cp
import numpy as np
import pytest

from rexfs.problem.grasp_map import grasp_matrices, local_frames
from rexfs.search.common import evaluate
from rexfs.solvers.status import INFEASIBLE, OPTIMAL
from rexfs.search.subproblems import RelaxedLP, Subproblem2

from helpers import balanced_wrench, make_problem


def cvxpy_subproblem2(problem, idx, w, criterion="max"):
    """Eq. (8) written from scratch in world coordinates (no shared code with rexfs but G)."""
    c = problem.candidates
    d = c.dim
    G = grasp_matrices(c.points[idx], problem.wrench_set.origin)
    f = cp.Variable((len(idx), d))
    cons = []
    kind = problem.contact.kind
    tau = cp.Variable(len(idx)) if kind == "soft" else None
    total = 0
    for i, k in enumerate(idx):
        n_in = -c.normals[k]
        fn = f[i] @ n_in
        ft = f[i] - fn * n_in
        if kind == "point":
            cons.append(cp.norm(ft) <= c.mu[k] * fn)
        elif kind == "frictionless":
            cons += [ft == 0, fn >= 0]
        else:
            mt = problem.contact.torsional_mu
            cons.append(cp.norm(cp.hstack([ft / c.mu[k], cp.reshape(tau[i] / mt, (1,), order="C")])) <= fn)
        wr = G[i] @ f[i]
        if kind == "soft":
            wr = wr + cp.hstack([np.zeros(3), tau[i] * n_in])
        total = total + wr
    cons.append(total == -w)
    if criterion == "max":
        phi = cp.Variable()
        cons += [cp.norm(f[i]) <= phi for i in range(len(idx))]
        obj = phi
    else:
        obj = cp.norm(cp.vec(f, order="C"))
    prob = cp.Problem(cp.Minimize(obj), cons)
    prob.solve(solver=cp.CLARABEL)
    return prob.status, prob.value


@pytest.mark.parametrize("dim,contact", [(2, "point"), (3, "point"), (2, "frictionless"), (3, "frictionless"),
                                         (3, "soft")])
@pytest.mark.parametrize("criterion", ["max", "total"])
def test_subproblem2_matches_cvxpy(rng, dim, contact, criterion):
    m = 3 if dim == 2 else 4
    if contact == "frictionless":
        m = 4 if dim == 2 else 7
    fl = contact == "frictionless"
    p = make_problem(rng, 12, dim, m, l=2 if fl else 3, contact=contact, torsional_mu=0.05, origin_inside=not fl)
    sp2 = Subproblem2(p.data, m, criterion)
    checked = 0
    for _ in range(20 if fl else 6):
        idx = np.sort(rng.choice(12, m, replace=False))
        ws_ = p.wrench_set.vertices
        if fl:  # a wrench the combination can balance: minus a positive mix of its normal wrenches
            Gn = np.einsum("mDd,md->mD", grasp_matrices(p.candidates.points[idx], p.wrench_set.origin),
                           -p.candidates.normals[idx])
            ws_ = np.vstack([ws_, -rng.uniform(0.1, 1, m) @ Gn])
        for w in ws_:
            s = sp2.solve(idx, w)
            status, value = cvxpy_subproblem2(p, idx, w, criterion)
            if status == "optimal":
                assert s.status == OPTIMAL
                assert s.value == pytest.approx(value, rel=1e-5, abs=1e-7)
                checked += 1
            else:
                assert status == "infeasible" and s.status == INFEASIBLE
    assert checked > 0


def test_forces_balance_and_push_inward(rng):
    """The returned forces satisfy eq. (2) with the documented sign and lie in the cones."""
    p = make_problem(rng, 15, 3, 4, l=3, mu=0.5)
    for _ in range(200):  # a force-closure combination
        idx = np.sort(rng.choice(15, 4, replace=False))
        ev = evaluate(p, idx)
        if ev.status == OPTIMAL:
            break
    assert ev.status == OPTIMAL
    G = grasp_matrices(p.candidates.points[idx], p.wrench_set.origin)
    for j, w in enumerate(p.wrench_set.vertices):
        f = ev.forces[j]
        assert np.allclose(np.einsum("mDd,md->D", G, f), -w, atol=1e-6)
        n_in = -p.candidates.normals[idx]
        fn = (f * n_in).sum(1)
        ft = np.linalg.norm(f - fn[:, None] * n_in, axis=1)
        assert (fn >= -1e-7).all()
        assert (ft <= 0.5 * fn + 1e-6).all()
        assert np.linalg.norm(f, axis=1).max() == pytest.approx(ev.rho_per_vertex[j], rel=1e-5)


def test_dual_certifies_value(rng):
    """y = -z_balance: -w.y equals rho and sum_i sigma_i(y) = 1 (strong duality)."""
    p = make_problem(rng, 10, 3, 3, l=2, mu=0.3)
    sp2 = Subproblem2(p.data, 3)
    idx = np.array([1, 5, 8])
    w0 = -np.einsum("mDd,md->D", grasp_matrices(p.candidates.points[idx], p.wrench_set.origin),
                    -p.candidates.normals[idx])  # balanced by pushing along the normals
    frames = local_frames(p.candidates.normals)
    G = grasp_matrices(p.candidates.points, p.wrench_set.origin)
    checked = 0
    for w in [w0, *p.wrench_set.vertices]:
        s = sp2.solve(idx, w)
        if s.status != OPTIMAL:
            continue
        checked += 1
        y = s.dual
        assert -w @ y == pytest.approx(s.value, rel=1e-6)
        S = 0.0
        for k in idx:
            g = G[k].T @ y
            n_in = frames[k][:, 0]
            gn = g @ n_in
            gt = np.linalg.norm(g - gn * n_in)
            ang = np.arctan2(gt, gn)
            a = np.arctan(p.candidates.mu[k])
            S += np.linalg.norm(g) if ang <= a else max(0.0, np.linalg.norm(g) * np.cos(ang - a))
        assert S == pytest.approx(1.0, rel=1e-5)
    assert checked > 0


@pytest.mark.parametrize("dim", [2, 3])
def test_relaxed_lp_sandwiches_socp(rng, dim):
    """Relaxed Problem <= Subproblem 2 <= Modified Relaxed Problem (section IV-C)."""
    p = make_problem(rng, 12, dim, 3, l=3, mu=0.4)
    sp2 = Subproblem2(p.data, 3)
    lo, hi = RelaxedLP(p.data, 3), RelaxedLP(p.data, 3, modified=True)
    seen = 0
    for _ in range(8):
        idx = np.sort(rng.choice(12, 3, replace=False))
        for w in [balanced_wrench(p, idx, rng), *p.wrench_set.vertices]:
            s = sp2.solve(idx, w)
            a, b = lo.solve(idx, w), hi.solve(idx, w)
            if s.status == OPTIMAL:
                seen += 1
                assert a.status == OPTIMAL and a.value <= s.value * (1 + 1e-6) + 1e-9
                if b.status == OPTIMAL:
                    assert b.value >= s.value * (1 - 1e-6) - 1e-9
                    # the inscribed LP's forces are feasible for Subproblem 2 with phi = its value
                    f = hi.world_forces(idx, b.variables)
                    assert np.linalg.norm(f, axis=1).max() <= b.value * (1 + 1e-6) + 1e-9
            else:
                assert b.status == INFEASIBLE
    assert seen > 0


@pytest.mark.parametrize("dim,contact", [(2, "point"), (3, "point"), (3, "frictionless"), (3, "soft")])
def test_support_values_match_brute_force(rng, dim, contact):
    """sigma_i(y) = max g.f over cone and unit ball, checked by sampling the cone densely."""
    from rexfs.search.support import support_values

    p = make_problem(rng, 6, dim, 2, contact=contact, torsional_mu=0.05)
    Y = rng.normal(size=(40, p.data.D))
    sig = support_values(p.data, Y)
    G = grasp_matrices(p.candidates.points, p.wrench_set.origin)
    frames = local_frames(p.candidates.normals)
    for i in range(6):
        mu = p.candidates.mu[i]
        # dense sample of the cone boundary and axis, |f| = 1 (the max of a linear map on cone ∩ ball
        # is attained on the unit sphere or is 0)
        if dim == 2:
            a = np.linspace(-np.arctan(mu), np.arctan(mu), 2001)
            loc = np.stack([np.cos(a), np.sin(a)], 1)
        elif contact == "frictionless":
            loc = np.array([[1.0, 0, 0]])
        else:
            t = np.linspace(0, np.arctan(mu), 300)
            ph = np.linspace(0, 2 * np.pi, 600)
            T, P = np.meshgrid(t, ph)
            loc = np.stack([np.cos(T), np.sin(T) * np.cos(P), np.sin(T) * np.sin(P)], -1).reshape(-1, 3)
        F = loc @ frames[i].T
        g = Y @ G[i]  # (K, d)
        brute = np.maximum((g @ F.T).max(axis=1), 0.0)
        if contact == "soft":
            assert (sig[i] >= brute - 1e-9).all()  # an upper bound
        else:  # sampling can only under-estimate the max
            assert (sig[i] >= brute - 1e-9).all()
            assert np.allclose(sig[i], brute, rtol=1e-3, atol=1e-5)
