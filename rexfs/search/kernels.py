"""The compiled inner loops of the fast search: bounding a batch of tuples against the dual pool,
splitting tuples, the pool's per-node maxima and the support values' lever arms.

A tuple ``(A_1, ..., A_m)`` of tree nodes is pruned when some pool dual k has
``sum_f M[A_f, k] / h_k < cut`` (``M`` the per-node support maxima, ``cut = 1 / threshold``; see
:mod:`rexfs.search.fast`); a surviving tuple's bound is ``1 / min_k (sum_f M[A_f, k] / h_k)``.
In numpy that is a gather of m rows per tuple, m - 1 additions, a product and a reduction, each a
pass over a (tuples, K) temporary; this kernel makes one pass with no temporary, in blocks of
:data:`BLOCK` duals (their sums stay in L1), and stops a tuple's pass at the first block that prunes it.
Splitting tuples (:func:`split_tuples`: per tuple a handful of comparisons) and the pool's maxima
(:func:`node_maxima`: one bottom-up pass over the tree per batch of new duals) are compiled too.

numba (``@njit``, cached on disk) compiles them: the bound is the search's hot path (tens of
millions of tuples at 4 fingers and n = 1000), and nothing in numpy expresses "stop this row early".
The arithmetic is numpy's float32 in the same order, bit for bit (asserted in
tests/search/test_kernels.py): the caller's safety margin covers its rounding as before.
"""

from __future__ import annotations

import numpy as np
from numba import njit

BLOCK = 256  # duals between early-exit tests of the full pass (its sums stay in L1)


@njit(cache=True, nogil=True, boundscheck=False, fastmath={"nnan", "nsz"})
def bound_tuples(nm, K, invh, T, cut, alive, lb):  # pragma: no cover - compiled
    """For tuples ``T`` (B, m) of node ids, fills ``alive[b]`` (no dual prunes it) and ``lb[b]``
    (its bound ``1 / min_k q_k`` if alive, else 0).

    ``nm`` (nodes, >= K) float32 support maxima (the first ``K`` columns are the pool's), ``invh``
    (K,) float32 ``1 / h_k``, ``cut`` float32 >= 0. ``T`` has at least 4
    columns: fewer fingers are padded with a row of zeros of ``nm`` (adding 0 changes no sum), so the
    first four rows are summed in one fused loop.

    The sums are numpy's (``nm[A_1] + nm[A_2] + ...`` then ``* invh``, float32, in that order);
    their minimum is taken on the int32 bit patterns, which order non-negative floats as the floats
    do and, unlike a float minimum, vectorize (fastmath only promises no NaN and no signed zero)."""
    B, m = T.shape
    acc = np.empty(BLOCK, np.float32)
    bits = acc.view(np.int32)
    one = np.empty(1, np.float32)
    one[0] = cut
    cut_bits = one.view(np.int32)[0]
    full = K - K % BLOCK
    for b in range(B):
        low = np.int32(2147483647)
        k0 = 0
        while k0 < full and low >= cut_bits:  # whole blocks: fixed trip counts, vectorized
            r0, r1 = nm[T[b, 0], k0:k0 + BLOCK], nm[T[b, 1], k0:k0 + BLOCK]
            r2, r3 = nm[T[b, 2], k0:k0 + BLOCK], nm[T[b, 3], k0:k0 + BLOCK]
            for i in range(BLOCK):
                acc[i] = ((r0[i] + r1[i]) + r2[i]) + r3[i]
            for f in range(4, m):
                row = nm[T[b, f], k0:k0 + BLOCK]
                for i in range(BLOCK):
                    acc[i] += row[i]
            h = invh[k0:k0 + BLOCK]
            for i in range(BLOCK):
                acc[i] *= h[i]
            for i in range(BLOCK):
                low = min(low, bits[i])
            k0 += BLOCK
        if low >= cut_bits:
            for k in range(full, K):  # the last partial block
                s = nm[T[b, 0], k]
                for f in range(1, m):
                    s += nm[T[b, f], k]
                acc[0] = s * invh[k]
                low = min(low, bits[0])
        if low < cut_bits:
            alive[b] = False
            lb[b] = 0.0
        else:
            alive[b] = True
            bits[0] = low
            lb[b] = 1.0 / np.float64(acc[0]) if acc[0] > 0 else np.inf


@njit(cache=True, nogil=True, boundscheck=False)
def split_tuples(T, size, left, right):  # pragma: no cover - compiled
    """The children of tuples ``T`` (B, m): the largest node v of each (its first occurrence) is
    replaced, where it occurs q times, by a copies of ``left[v]`` then q - a of ``right[v]`` for every
    a the children's sizes allow. Grouped by a (all a = 0 children first, then a = 1, ...), each group
    in the order of ``T``."""
    B, m = T.shape
    node = np.empty(B, np.int64)
    q = np.empty(B, np.int64)
    count = 0
    for b in range(B):
        best = -1
        for f in range(m):
            if size[T[b, f]] > best:
                best = size[T[b, f]]
                node[b] = T[b, f]
        c = 0
        for f in range(m):
            c += T[b, f] == node[b]
        q[b] = c
        v = node[b]
        for a in range(c + 1):
            count += a <= size[left[v]] and c - a <= size[right[v]]
    out = np.empty((count, m), T.dtype)
    row = 0
    for a in range(m + 1):
        for b in range(B):
            v = node[b]
            if a > q[b] or a > size[left[v]] or q[b] - a > size[right[v]]:
                continue
            seen = 0
            for f in range(m):
                if T[b, f] == v:
                    out[row, f] = left[v] if seen < a else right[v]
                    seen += 1
                else:
                    out[row, f] = T[b, f]
            row += 1
    return out


@njit(cache=True, nogil=True, boundscheck=False)
def node_maxima(store, n32, leaf_of, sigma, left, right, c0):  # pragma: no cover - compiled
    """Columns ``c0 : c0 + k`` of the pool from the candidates' support values ``sigma`` (n, k):
    ``store`` keeps them (float64), ``n32`` gets each leaf its candidate's value rounded up to
    float32 and each inner node the larger of its children's (reversed node order is bottom-up;
    rounding up commutes with the maximum, so these are the float64 maxima rounded up)."""
    n, k = sigma.shape
    for i in range(n):
        for j in range(k):
            store[i, c0 + j] = sigma[i, j]
            n32[leaf_of[i], c0 + j] = np.nextafter(np.float32(sigma[i, j]), np.float32(np.inf))
    for v in range(len(left) - 1, -1, -1):
        if left[v] >= 0:
            for j in range(k):
                n32[v, c0 + j] = max(n32[left[v], c0 + j], n32[right[v], c0 + j])


@njit(cache=True, nogil=True, boundscheck=False)
def lever_arms(Y, r):  # pragma: no cover - compiled
    """g (n, K, d): ``G_i^T y_k`` for every candidate lever ``r_i`` (n, d) and dual ``y_k`` (rows of Y):
    3D ``y_f + y_m x r_i``, 2D ``(y_fx - r_y y_m, y_fy + r_x y_m)`` (:mod:`rexfs.search.support`),
    each term in numpy's order."""
    n, d, K = r.shape[0], r.shape[1], Y.shape[0]
    g = np.empty((n, K, d))
    for i in range(n):
        for k in range(K):
            if d == 2:
                g[i, k, 0] = Y[k, 0] - r[i, 1] * Y[k, 2]
                g[i, k, 1] = Y[k, 1] + r[i, 0] * Y[k, 2]
            else:
                g[i, k, 0] = Y[k, 0] + Y[k, 4] * r[i, 2] - Y[k, 5] * r[i, 1]
                g[i, k, 1] = Y[k, 1] + Y[k, 5] * r[i, 0] - Y[k, 3] * r[i, 2]
                g[i, k, 2] = Y[k, 2] + Y[k, 3] * r[i, 1] - Y[k, 4] * r[i, 0]
    return g


def _load() -> None:
    """Call each kernel once on tiny inputs: numba's one-off start-up (about 0.2 s: its compiler
    target and the cached machine code) happens at import, like any import, not in the first search."""
    T = np.zeros((1, 4), np.int64)
    none = np.full(1, -1, np.int64)
    bound_tuples(np.zeros((2, 1), np.float32), 1, np.ones(1, np.float32), T, np.float32(0), np.ones(1, bool),
                 np.zeros(1))
    split_tuples(T, np.ones(1, np.int64), none, none)
    node_maxima(np.zeros((1, 1)), np.zeros((2, 1), np.float32), np.zeros(1, np.int64), np.ones((1, 1)), none, none, 0)
    lever_arms(np.zeros((1, 6)), np.zeros((1, 3)))
    from ..problem.contacts import PointContact  # its support is compiled too (every new dual of the pool)

    PointContact().support(np.zeros((1, 1, 3)), np.zeros((1, 3)), np.zeros(1), np.zeros((1, 3)))


_load()
