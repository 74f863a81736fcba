"""The compiled kernels of the fast search (rexfs/search/kernels.py) against numpy written out in full:
the same pruning decisions and bounds bit for bit, the same children in the same order."""

import numpy as np
import pytest

from rexfs import GraspProblem
from rexfs import wrench_set as ws
from rexfs.geometry import paper_prism
from rexfs.search.fast import FastSearch
from rexfs.search.kernels import BLOCK, bound_tuples, split_tuples


def numpy_bound(nm, K, invh, T, cut):
    """The bound as numpy's dense pass: S = nm[A_1] + ... (float32, in that order), q = S / h."""
    S = nm[T[:, 0], :K].copy()
    for f in range(1, T.shape[1]):
        S += nm[T[:, f], :K]
    q = (S * invh).min(axis=1)
    alive = q >= cut
    with np.errstate(divide="ignore"):
        return alive, np.where(alive, 1 / q.astype(float), 0.0)


def numpy_split(T, size, left, right):
    """The split of the search before it was compiled (fast.py before its compiled kernels)."""
    col = size[T].argmax(axis=1)
    node = T[np.arange(len(T)), col]
    same = T == node[:, None]
    q = same.sum(axis=1)
    L, R = left[node], right[node]
    rank = np.cumsum(same, axis=1) - 1
    out = []
    for a in range(T.shape[1] + 1):
        ok = (a <= q) & (a <= size[L]) & (q - a <= size[R])
        if ok.any():
            Tc = T[ok].copy()
            repl = np.where(rank[ok] < a, L[ok][:, None], R[ok][:, None])
            Tc[same[ok]] = repl[same[ok]]
            out.append(Tc)
    return np.vstack(out)


@pytest.mark.parametrize("m", [4, 5, 6])
@pytest.mark.parametrize("K", [7, BLOCK, 3 * BLOCK + 41])
def test_bound_kernel_is_numpy_bit_for_bit(m, K):
    rng = np.random.default_rng(K + m)
    nodes = 300
    nm = np.zeros((nodes + 1, K + 5), np.float32)  # spare columns (the pool's capacity) and the zero row
    nm[:nodes] = rng.random((nodes, K + 5), np.float32) * rng.random(K + 5).astype(np.float32)
    nm[: nodes // 2, 3] = 0  # a dual that tuples of the first half's nodes do not reach: S = 0, q = 0
    invh = (1 / rng.uniform(0.1, 2, K)).astype(np.float32)
    T = np.sort(rng.integers(0, nodes, (700, m)), axis=1)
    q = numpy_bound(nm, K, invh, T, np.float32(0))[1]
    for cut in [0.0, *np.quantile(1 / q[np.isfinite(q)], [0.1, 0.5, 0.9])]:
        cut = np.float32(cut)
        alive, lb = np.ones(len(T), bool), np.zeros(len(T))
        bound_tuples(nm, K, invh, T, cut, alive, lb)
        ref_alive, ref_lb = numpy_bound(nm, K, invh, T, cut)
        assert 0 < ref_alive.sum() <= len(T) and (cut == 0 or not ref_alive.all())
        np.testing.assert_array_equal(alive, ref_alive)
        np.testing.assert_array_equal(lb, ref_lb)
    # forgery: a larger support maximum at one node must raise its tuples' q, never lower it
    alive0, lb0 = np.ones(len(T), bool), np.zeros(len(T))
    bound_tuples(nm, K, invh, T, np.float32(0), alive0, lb0)
    nm[T[0, 0], :K] += 1
    alive1, lb1 = np.ones(len(T), bool), np.zeros(len(T))
    bound_tuples(nm, K, invh, T, np.float32(0), alive1, lb1)
    assert lb1[0] < lb0[0]


def dense_bound(fs, T):
    """The search's bound in one dense numpy pass: every tuple against the whole pool, h / S in float32."""
    from rexfs.search.fast import SAFETY

    pool = fs.pool
    nm = pool.node_max32
    S = nm[T[:, 0]].copy()
    for f in range(1, T.shape[1]):
        S += nm[T[:, f]]
    h = pool.h
    thr = min(fs._threshold(), fs.rho_cap)
    alive = ~(S < (h / (thr * (1 + SAFETY))).astype(np.float32)).any(axis=1)
    lb = np.zeros(len(T))
    with np.errstate(divide="ignore"):
        lb[alive] = (h.astype(np.float32) / S[alive]).max(axis=1)
    return alive, lb


def test_search_bound_matches_the_dense_bound_on_a_real_pool():
    obj, cands = paper_prism(7, 3)
    p = GraspProblem(cands, ws.paper_box(obj.measure, obj.gamma), 3)
    fs = FastSearch(p, tol=1e-6)
    fs.run()
    T = np.sort(np.random.default_rng(0).integers(0, len(fs.tree.lo), (3000, 3)), axis=1)
    for rho in [fs.st.incumbent, 0.5 * fs.st.incumbent, np.inf]:
        fs.st.incumbent = rho  # the threshold the two passes prune against
        a1, b1 = fs._bound(T)
        a2, b2 = dense_bound(fs, T)
        np.testing.assert_array_equal(a1, a2)
        np.testing.assert_allclose(b1[a1], b2[a2], rtol=1e-6)  # dense: h / S in float32


@pytest.mark.parametrize("m", [2, 3, 5])
def test_split_kernel_is_the_numpy_split(m):
    obj, cands = paper_prism(13, 7)
    p = GraspProblem(cands, ws.paper_box(obj.measure, obj.gamma), m)
    fs = FastSearch(p, tol=1e-6)
    tree = fs.tree
    T = np.zeros((1, m), np.int64)
    for _ in range(12):
        T = T[(tree.left[T] >= 0).any(axis=1)]
        out = split_tuples(T, tree.size, tree.left, tree.right)
        np.testing.assert_array_equal(out, numpy_split(T, tree.size, tree.left, tree.right))
        assert fs.count_combinations(out) == pytest.approx(fs.count_combinations(T), rel=1e-12)
        T = out[np.random.default_rng(len(out)).permutation(len(out))[:4000]]
    assert (np.diff(tree.lo[T], axis=1) >= 0).all() and len(T) > 1000  # canonical: in tree order


def test_pool_maxima_are_the_numpy_maxima():
    """Every node's column is the max of its members' support values, float32 rounded up."""
    from rexfs.search.support import support_values

    obj, cands = paper_prism(7, 3)
    p = GraspProblem(cands, ws.paper_box(obj.measure, obj.gamma), 3)
    fs = FastSearch(p, tol=1e-6)
    pool, tree = fs.pool, fs.tree
    sigma = support_values(p.data, pool.Y)  # (n, K)
    members = [tree.order[tree.lo[v]: tree.hi[v]] for v in range(len(tree.lo))]
    ref = np.array([sigma[idx].max(axis=0) for idx in members])
    np.testing.assert_array_equal(pool._sigma[:, : pool.K], sigma)
    r32 = np.nextafter(ref.astype(np.float32), np.float32(np.inf))
    np.testing.assert_array_equal(pool.node_max32, r32)
    assert (pool.node_max32 >= ref).all() and not pool._n32[pool.zero_row].any()
    assert np.array_equal(pool.combination_sums(np.array([[0, 5, 9]]))[0], sigma[[0, 5, 9]].sum(axis=0))
    K = pool.K
    assert pool.add(-pool.Y[:3] + 1e-3) == 3 and pool.K == K + 3  # new duals land in the next columns
    sigma = support_values(p.data, pool.Y[K:])
    new = np.nextafter(sigma.max(axis=0).astype(np.float32), np.float32(np.inf))
    np.testing.assert_array_equal(pool.node_max32[0, K: K + 3], new)
    assert pool.add(pool.Y[:5]) == 0  # duplicates are dropped


@pytest.mark.parametrize("copies", [3, 1200])  # a solve's few duals (the k x k test), a whole pool (sorted)
def test_pool_drops_near_duplicates_within_a_batch_and_keeps_the_first(copies):
    obj, cands = paper_prism(7, 3)
    p = GraspProblem(cands, ws.paper_box(obj.measure, obj.gamma), 3)
    pool = FastSearch(p, tol=1e-6).pool
    rng = np.random.default_rng(1)
    Y = rng.normal(size=(copies, p.data.D))
    Y /= np.linalg.norm(Y, axis=1)[:, None]
    Y = Y[(-Y @ pool.V.T).max(axis=1) > 1e-9]  # only duals the pool keeps (h > 0)
    batch = np.vstack([Y, Y[::-1] * (1 + 1e-14), 2 * Y[:1]])  # each again, reversed and rescaled: duplicates
    assert (len(batch) > 1024) == (copies > 3)  # both paths of DualPool.add
    K = pool.K
    assert pool.add(batch) == len(Y)
    np.testing.assert_allclose(pool.Y[K:], Y, rtol=0, atol=1e-15)  # the first of each, in batch order
    moved = Y[:1] + 1e-4 * rng.normal(size=(1, p.data.D))  # a forgery: a nearby dual is not a duplicate
    assert pool.add(moved) == 1


@pytest.mark.parametrize("d", [2, 3])
def test_lever_arms_are_the_numpy_lever_arms(d):
    """support_values' g = G_i^T y (kernels.lever_arms) against numpy written out, bit for bit."""
    from rexfs.search.kernels import lever_arms

    rng = np.random.default_rng(2)
    Y, r = rng.normal(size=(7, 3 if d == 2 else 6)), rng.normal(size=(11, d))
    if d == 2:
        ref = np.stack([Y[None, :, 0] - r[:, 1, None] * Y[None, :, 2],
                        Y[None, :, 1] + r[:, 0, None] * Y[None, :, 2]], axis=2)
    else:
        yf, ym = Y[:, :3], Y[:, 3:]
        ref = np.stack([yf[None, :, i] + ym[None, :, j] * r[:, k, None] - ym[None, :, k] * r[:, j, None]
                        for i, (j, k) in enumerate(((1, 2), (2, 0), (0, 1)))], axis=2)
        np.testing.assert_allclose(ref, yf[None] + np.cross(ym[None], r[:, None]), rtol=0, atol=1e-14)
    np.testing.assert_array_equal(lever_arms(Y, r), ref)
