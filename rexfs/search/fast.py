"""Certified global search with dual support bounds over a tree of candidate clusters.

The bound (:mod:`rexfs.search.support`): for any dual vector y, every combination N satisfies
``rho_N >= h(y) / S_N(y)`` with ``S_N(y) = sum_{i in N} sigma_i(y)``. A *pool* of duals -- a
deterministic spread of directions, then the duals and infeasibility rays of every Subproblem 2 the
search solves -- bounds every combination at the cost of additions.

Combinations are grouped by a binary tree over the candidates (bisection in position and normal, so
that a node's members have similar wrench maps). A *tuple* ``(A_1, ..., A_m)`` of tree nodes (nodes
identical or disjoint, sorted by their position in tree order) stands for every combination with
one contact in each ``A_f``; since ``sigma_i(y) <= max_{a in A} sigma_a(y)`` for ``i in A``,

    rho_N >= max_k h(y_k) / sum_f max_{a in A_f} sigma_a(y_k)     for every N in the tuple,

a bound that stays tight while the tuple's nodes are small -- unlike "a partial combination plus
the best remaining candidates". The search starts from ``(root, ..., root)`` (all C(n, m)
combinations), prunes tuples whose bound exceeds the incumbent, splits the largest node of each
survivor, and solves Subproblem 1 exactly (clarabel) only at surviving single combinations -- best
bound first, the vertex with the largest bound first, stopping once a vertex exceeds the incumbent.
Every solved vertex adds its dual to the pool, which tightens all later bounds.

The incumbent comes from the same search run on a coarse subset of representative candidates
(recursively), refined by a local search in the clusters of the coarse optimum's contacts
(coarse-to-fine, the REFS paper's suggestion).

Bounding a batch of tuples (:meth:`FastSearch._bound`) and splitting it (:meth:`FastSearch._split`)
are compiled (:mod:`.kernels`, numba): each tuple's sums against the pool in L1-sized blocks of duals,
stopped at the first block that prunes it.

Memory grows with the pool and the depth-first stack of tuple batches, never with C(n, m); the
pool's support values (n x K float64) and per-node maxima ((2n - 1) x K float32) are kept within
``POOL_MEMORY`` bytes by capping K (later duals are dropped: the bounds stay valid, only less tight);
each coarser level of the warm start gets half its parent's budget, so all of them together stay
within a second one.

Anytime: stopped by its deadline or an interrupt (:mod:`.progress`), the search keeps its incumbent
and proves ``lower_bound`` = the least of the incumbent and the bounds of every open tuple
(:meth:`FastSearch.open_lower_bound`). Running, it keeps a trace of the incumbent and of a proved lower
bound over time (:meth:`FastSearch.trace_point`): every open batch carries the least bound of its
parents, valid for every combination it stands for, so the trace costs no extra bounding.
"""

from __future__ import annotations

import copy
import heapq
import time
from dataclasses import dataclass, field
from functools import cached_property
from math import comb

import numpy as np
from scipy.spatial import cKDTree

from ..problem.grasp_problem import GraspProblem
from ..problem.scaling import INFEASIBLE_RATIO, UnitScaling
from ..solvers.status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL
from ..status import ABOVE_BOUND
from .subproblems import Subproblem2
from .support import support_values
from .kernels import bound_tuples, node_maxima, split_tuples
from .common import margin, within
from .progress import Progress, SearchInterrupted, SearchStopped, SearchTimeout, stop_requested
from .result import MethodOutcome

BATCH = 2048  # tuples bounded at once
PARALLEL_SPLIT = 4096  # open tuples per worker before the search is dealt to worker processes
SAFETY = 1e-6  # extra relative margin for the float32 bound arithmetic
POOL_MEMORY = 512 * 2**20  # bytes for the pool's support values and per-node maxima; caps K for large n
POOL_MIN = 32  # the pool size the cap never goes below
SAME_DUAL = 1 - 1e-12  # unit duals with a larger dot product are one dual (the pool keeps the first)
SUPPORT_CHUNK = 2**20  # candidates x duals evaluated at once by support_values (bounds its temporaries)
TRACE_INTERVAL = 0.05  # s between the trace's lower-bound points (incumbent changes always make one)
TRACE_LENGTH = 256  # the trace's most points: beyond, every other interior point is dropped


# --------------------------------------------------------------------------------------------------
# cluster tree


@dataclass(frozen=True, eq=False)
class CandidateTree:
    """Binary tree over candidates; node ``v`` holds ``order[lo[v]:hi[v]]`` (contiguous in tree order).

    Children are created after their parent, so reversed node order is a valid bottom-up order."""

    order: np.ndarray  # tree position -> candidate index
    lo: np.ndarray
    hi: np.ndarray
    left: np.ndarray  # -1 for leaves
    right: np.ndarray
    depth: np.ndarray

    @cached_property
    def size(self) -> np.ndarray:
        return self.hi - self.lo

    @property
    def leaf_of(self) -> np.ndarray:
        """candidate index -> its leaf node."""
        out = np.empty(len(self.order), dtype=np.int64)
        leaves = np.flatnonzero(self.left < 0)
        out[self.order[self.lo[leaves]]] = leaves
        return out

    @staticmethod
    def features(points: np.ndarray, normals: np.ndarray, normal_weight: float = 2.0) -> np.ndarray:
        """Positions scaled to unit radius beside weighted normals: nearby members share a face."""
        p = np.asarray(points, float)
        scale = max(np.linalg.norm(p - p.mean(0), axis=1).max(), 1e-12)
        return np.hstack([(p - p.mean(0)) / scale, normal_weight * np.asarray(normals, float)])

    @classmethod
    def build(cls, points: np.ndarray, normals: np.ndarray, normal_weight: float = 2.0,
              check=None) -> "CandidateTree":
        """Median bisection along the widest feature (see :meth:`features`); ``check()`` is called
        every few thousand nodes (the run's deadline and interrupt checks)."""
        X = cls.features(points, normals, normal_weight)
        n = len(X)
        N = 2 * n - 1
        order = np.arange(n)
        lo, hi = np.zeros(N, np.int64), np.zeros(N, np.int64)
        left, right = np.full(N, -1, np.int64), np.full(N, -1, np.int64)
        depth = np.zeros(N, np.int64)
        lo[0], hi[0] = 0, n
        count, stack = 1, [0]
        while stack:
            v = stack.pop()
            if check is not None and v % 4096 == 0:
                check()
            a, b = lo[v], hi[v]
            if b - a <= 1:
                continue
            idx = order[a:b]
            spread = X[idx].max(0) - X[idx].min(0)
            dim = int(np.argmax(spread))
            idx = idx[np.argsort(X[idx, dim], kind="stable")]
            order[a:b] = idx
            mid = a + (b - a) // 2
            for child, (c0, c1) in ((count, (a, mid)), (count + 1, (mid, b))):
                lo[child], hi[child], depth[child] = c0, c1, depth[v] + 1
            left[v], right[v] = count, count + 1
            stack += [count, count + 1]
            count += 2
        return cls(order, lo, hi, left, right, depth)

    def representatives(self, target: int) -> tuple[np.ndarray, np.ndarray]:
        """A cut of about ``target`` nodes (largest split first) and one medoid-like member each
        (the member in the middle of the node's range)."""
        size = self.size.tolist()  # once: the property builds a new array per call
        left, right = self.left.tolist(), self.right.tolist()
        heap = [(-size[0], 0)]
        while len(heap) < target:
            s, v = heapq.heappop(heap)
            if left[v] < 0:
                heapq.heappush(heap, (s, v))
                break
            for c in (left[v], right[v]):
                heapq.heappush(heap, (-size[c], c))
        nodes = np.array(sorted(v for _, v in heap))
        reps = self.order[(self.lo[nodes] + self.hi[nodes]) // 2]
        return nodes, reps


# --------------------------------------------------------------------------------------------------
# dual pool


class DualPool:
    """Dual vectors (unit rows of Y, each with h(y) > 0) and their per-node support maxima.

    Every array has room for ``_cap`` duals (doubled when full, up to ``max_size``); the first
    :attr:`K` rows / columns are the pool."""

    def __init__(self, problem: GraspProblem, tree: CandidateTree, memory: int = POOL_MEMORY):
        self.problem, self.tree = problem, tree
        self.V = problem.wrench_set.vertices
        self.K = 0
        n, N = problem.candidates.n, len(tree.lo)
        per_dual = 8 * n + 4 * (N + 1)
        self.max_size = max(POOL_MIN, int(memory) // per_dual)
        self._allocate(min(512, self.max_size))
        self._leaf_of = tree.leaf_of

    def _allocate(self, cap: int) -> None:
        """(Re)allocate every array for ``cap`` duals, keeping the first K: the candidates' support
        values (float64, exact sums for single combinations) and every node's maxima (float32)."""
        K, N, D = self.K, len(self.tree.lo), self.problem.data.D
        sigma, n32 = np.zeros((self.problem.candidates.n, cap)), np.zeros((N + 1, cap), np.float32)  # last row: 0
        Y, H, h = np.zeros((cap, D)), np.zeros((cap, len(self.V))), np.zeros(cap)
        if K:
            sigma[:, :K], n32[:, :K] = self._sigma[:, :K], self._n32[:, :K]
            Y[:K], H[:K], h[:K] = self.Y, self.H, self.h
        self._cap, self._sigma, self._n32, self._Y, self._H, self._h = cap, sigma, n32, Y, H, h

    @property
    def Y(self) -> np.ndarray:
        """(K, D) the duals."""
        return self._Y[: self.K]

    @property
    def H(self) -> np.ndarray:
        """(K, l) ``-w_j . y_k``."""
        return self._H[: self.K]

    @property
    def h(self) -> np.ndarray:
        """(K,) ``h(y_k) = max_j (-w_j . y_k)``."""
        return self._h[: self.K]

    def __getstate__(self):  # ship the duals, not the derived per-node maxima
        state = {k: v for k, v in self.__dict__.items() if k not in ("_sigma", "_n32", "_Y", "_H", "_h")}
        state["Y"] = self.Y.copy()
        return state

    def __setstate__(self, state):
        Y = state.pop("Y")
        self.__dict__.update(state)
        self.K = 0
        self._allocate(min(512, self.max_size))
        self.add(Y)

    def __deepcopy__(self, memo):  # a copy in the same process: the arrays, not recomputed from the duals
        out = object.__new__(DualPool)
        arrays = ("_sigma", "_n32", "_Y", "_H", "_h")
        out.__dict__.update({k: copy.deepcopy(v, memo) for k, v in self.__dict__.items() if k not in arrays})
        out.__dict__.update({k: getattr(self, k).copy() for k in arrays})
        return out

    @property
    def node_max32(self) -> np.ndarray:
        """(nodes, K) float32 per-node support maxima, rounded up (sums of maxima only grow: the bound
        stays valid)."""
        return self._n32[:-1, : self.K]

    @property
    def zero_row(self) -> int:
        """The row of :attr:`_n32` that holds zeros (pads tuples for :func:`.kernels.bound_tuples`)."""
        return len(self.tree.lo)

    def add(self, Y, check=None) -> int:
        """Add duals (rows); drops those with h <= 0 and near-duplicates, and those beyond
        ``max_size``. Returns how many were added. ``check()`` runs between chunks (deadline)."""
        Y = np.atleast_2d(np.asarray(Y, float))
        Y = Y[np.isfinite(Y).all(1)]
        nrm = np.linalg.norm(Y, axis=1)
        Y = Y[nrm > 0] / nrm[nrm > 0, None]
        H = -Y @ self.V.T
        keep = H.max(1) > 1e-12
        Y, H = Y[keep], H[keep]
        if len(Y) and self.K:
            dup = (Y @ self.Y.T).max(1) > SAME_DUAL
            Y, H = Y[~dup], H[~dup]
        if 1 < len(Y) <= 1024:  # near-duplicates within the batch, by the same test (a solve's few duals)
            new = ~np.triu(Y @ Y.T > SAME_DUAL, 1).any(axis=0)
            Y, H = Y[new], H[new]
        elif len(Y) > 1:  # a whole pool (a copy shipped to a worker): sorting beats the k x k products
            _, first = np.unique(np.round(Y, 12), axis=0, return_index=True)
            first = np.sort(first)
            Y, H = Y[first], H[first]
        K0 = self.K
        Y, H = Y[: self.max_size - K0], H[: self.max_size - K0]  # a full pool drops new duals
        k = len(Y)
        if k == 0:
            return 0
        if K0 + k > self._cap:
            self._allocate(min(self.max_size, max(2 * self._cap, K0 + k)))
        step = max(1, SUPPORT_CHUNK // max(1, self.problem.candidates.n))
        tree = self.tree
        for a in range(0, k, step):
            if check is not None:
                check()
            sigma = support_values(self.problem.data, Y[a: a + step])  # (n, step)
            node_maxima(self._sigma, self._n32, self._leaf_of, sigma, tree.left, tree.right, K0 + a)
        self._Y[K0: K0 + k], self._H[K0: K0 + k], self._h[K0: K0 + k] = Y, H, H.max(1)
        self.K = K0 + k
        return k

    def combination_sums(self, combos: np.ndarray) -> np.ndarray:
        """S_N(y_k) for candidate-index combinations (B, m) -> (B, K)."""
        return self._sigma[combos, : self.K].sum(axis=1)

    def vertex_bounds(self, combo, top: int = 32) -> np.ndarray:
        """Per-vertex lower bounds max_k (-w_j . y_k) / S_N(y_k) for one combination: (l,), over the
        ``top`` duals with the largest bound h_k / S_k (the order in which Subproblem 1 tries the
        vertices; the other duals rarely decide it and would cost a (K, l) division)."""
        if not self.K:
            return np.zeros(len(self.V))
        S = self.combination_sums(np.asarray(combo)[None, :])[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.K > top:
                k = np.argpartition(-np.where(S > 0, self.h / S, np.inf), top)[:top]
                S, H = S[k], self.H[k]
            else:
                H = self.H
            R = np.where(S[:, None] > 0, H / S[:, None], np.where(H > 0, np.inf, -np.inf))
        return R.max(axis=0)


def spread_directions(D: int, count: int, seed: int = 0) -> np.ndarray:
    """Unit vectors in R^D, the same for the same ``seed``: the +-axes, then ``count`` normalized normal
    draws (uniform on the sphere)."""
    eye = np.eye(D)
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(count, D))
    X /= np.linalg.norm(X, axis=1, keepdims=True)
    return np.vstack([eye, -eye, X])


# --------------------------------------------------------------------------------------------------
# the search


@dataclass
class SearchState:
    """What a search has found so far: what :func:`rexfs.search.certificate.build_certificate` reads and
    what an engine merges the findings of its workers into."""

    incumbent: float = np.inf  # the K-th best value when looking for the top K
    best: list = field(default_factory=list)  # [(value, combo tuple)] sorted, at most top entries
    solved: dict = field(default_factory=dict)  # combo tuple -> value (inf if infeasible / above the bound)
    unresolved: list = field(default_factory=list)
    solver_decided: list = field(default_factory=list)  # [{"contacts", "vertex", "value"}] see solve_exact
    counters: dict = field(default_factory=lambda: {"socp": 0, "lp": 0, "subproblem1": 0, "tuples": 0,
                                                    "tuples_pruned": 0, "leaves": 0, "leaves_pruned": 0})


@dataclass
class PartResult:
    """What a worker process hands back after searching its share of the open tuples
    (:func:`_run_part`), to be merged into the engine that dealt it (:meth:`FastSearch.search_in_parallel`)."""

    best: list  # the worker's best list [(value, combo)]
    duals: np.ndarray  # its whole pool (the merge drops the duals the engine has)
    counters: dict  # its counters: the dealing engine's at the start (kept in ``_base_counters``) plus its own
    solver_decided: list  # the combinations the solver decided, as SearchState.solver_decided
    unresolved: list  # the combinations whose solver failed
    solved: dict  # combo -> value, the combinations it solved exactly
    open_tuples: list  # the tuple batches it left open (stopped early), else empty
    stopped: str | None  # the status of the stop that ended it (timeout / interrupted), None: it finished


class FastSearch:
    """One certified search (see module docstring). ``top`` keeps the K best combinations.

    An engine that runs the search elsewhere (:class:`rexfs.search.dask_search.DaskSearch`) subclasses
    it through these hooks only; everything with a leading underscore is internal:

    * :meth:`run` -- the whole search (override to set up and tear down around ``super().run(jobs)``);
    * :meth:`frontier_size` -- how many open tuples the depth-first start collects before the parallel
      phase (``jobs`` > 1);
    * :meth:`search_in_parallel` -- the parallel phase: the open tuples searched by ``jobs`` workers,
      their findings merged into :attr:`st` and :attr:`pool`; stopped early, it leaves the tuples still
      open in :attr:`stack` and raises :class:`~rexfs.search.progress.SearchStopped`;
    * :meth:`depth_first` -- the depth-first search of the open batches in :attr:`stack` (what a worker
      runs on its share, after :meth:`set_open`); :attr:`between_batches` says when stopping it leaves
      nothing half done (:attr:`stack` then holds every open tuple);
    * :meth:`record` -- a combination's exact value into the best list (an incumbent found elsewhere);
    * :attr:`st` (:class:`SearchState`), :attr:`pool` (:class:`DualPool`) and :attr:`progress`: read,
      merged into, replaced by a worker's own progress hook.
    """

    def __init__(self, problem: GraspProblem, *, tol: float, top: int = 1, progress: Progress | None = None,
                 criterion: str = "max", pool_size: int = 256, coarse: int = 24, tree: CandidateTree | None = None,
                 stage: str = "", pool_memory: int = POOL_MEMORY):
        self.problem, self.tol, self.top = problem, tol, max(1, int(top))
        self.progress = progress or Progress("fast", False)
        self.stage = stage  # prefix of the progress lines (the warm start's coarse searches)
        self.progress(lambda: f"{stage}{problem.candidates.n} candidates, {problem.fingers} fingers, "
                              f"{problem.combinations:.4g} combinations: building the cluster tree and dual pool")
        self.sp2 = Subproblem2(problem.data, problem.fingers, criterion)
        self.criterion = criterion
        self.stack: list = []  # open tuple batches (the anytime bound covers them)
        self._pending = None  # the batch being processed, until its children are on the stack
        # proved lower bounds of the open batches (their parents' least bound; parallel to the stack
        # inside depth_first) and of the pending one: the anytime trace's lower bound, at no bounding cost
        self._floors: list = []
        self._floor, self._pending_floor = 0.0, 0.0  # the least open bound last seen; the pending batch's
        self._t0 = time.perf_counter()
        self.trace: list = []  # [(s since start, best value found or inf, proved lower bound)]
        self.tree = tree or CandidateTree.build(problem.candidates.points, problem.candidates.normals,
                                                check=lambda: self.progress(lambda: f"{stage}building the cluster tree"))
        self.tree_features = CandidateTree.features(problem.candidates.points, problem.candidates.normals)
        self.pool = DualPool(problem, self.tree, pool_memory)
        self.pool_memory = pool_memory
        D, l = problem.data.D, len(problem.wrench_set)
        spread = spread_directions(D, max(0, min(pool_size, self.pool.max_size - 2 * D - l)))  # W_R's duals fit too
        self.pool.add(spread, check=lambda: self.progress(lambda: f"{stage}support values of the dual pool"))
        self.pool.add(-problem.wrench_set.vertices)  # y = -w_j makes vertex j's height |w_j|
        self.coarse = coarse
        self.st = SearchState()
        self.V = problem.wrench_set.vertices
        # bounds above INFEASIBLE_RATIO times the task's own scale count as "no finite grasp"
        self.rho_cap = INFEASIBLE_RATIO * UnitScaling.of(problem).force

    # -- incumbent bookkeeping ------------------------------------------------------------------
    def _threshold(self) -> float:
        inc = self.st.incumbent
        return inc + margin(inc, self.tol) if np.isfinite(inc) else np.inf

    def record(self, combo: tuple, value: float) -> None:
        """Add a combination (sorted candidate indices) with its exact Subproblem 1 ``value`` to the
        best list (hook: also an incumbent another engine found); the incumbent follows."""
        best = self.st.best
        if any(c == combo for _, c in best):
            return
        best.append((value, combo))
        best.sort()
        # keep the top K plus everything tied with the K-th
        if len(best) > self.top:
            kth = best[self.top - 1][0]
            limit = kth + margin(kth, self.tol)
            del best[next((i for i, (v, _) in enumerate(best) if i >= self.top and v > limit), len(best)):]
        if len(best) >= self.top:
            self.st.incumbent = best[self.top - 1][0]
        if best[0][1] == combo:
            self.trace_point(force=True)

    def trace_point(self, force: bool = False, lower: float | None = None) -> None:
        """Record (time, best value found, proved lower bound) in :attr:`trace`: when ``force``d (a new
        incumbent; the end) or at most every :data:`TRACE_INTERVAL` s; at most :data:`TRACE_LENGTH`
        points (every other interior one is dropped when full). ``lower``: a bound proved elsewhere
        (:meth:`open_lower_bound`); by default the least of the best value and the open batches'
        floors (pending included), a valid bound on every combination not yet pruned."""
        if self.stage:  # a coarse warm start's trace is not the search's
            return
        t = time.perf_counter() - self._t0
        if not force and self.trace and t - self.trace[-1][0] < TRACE_INTERVAL:
            return
        best = float(self.st.best[0][0]) if self.st.best else np.inf
        if lower is None:
            floors = self._floors + ([self._pending_floor] if self._pending is not None else [])
            self._floor = min(floors) if floors else self._floor
            lower = min([best, *floors])
        point = (t, best, min(best, float(lower)))
        if not force and self.trace and self.trace[-1][1:] == point[1:]:
            return
        self.trace.append(point)
        if len(self.trace) > TRACE_LENGTH:
            self.trace[1:-1] = self.trace[2:-1:2]

    # -- exact evaluation -------------------------------------------------------------------------
    def solve_exact(self, combo) -> float:
        """Subproblem 1 with early exit above the incumbent; every solved vertex feeds the pool."""
        key = tuple(int(c) for c in combo)
        if key in self.st.solved:
            return self.st.solved[key]
        idx = np.asarray(key)
        bounds = self.pool.vertex_bounds(idx)
        order = np.argsort(-bounds, kind="stable")
        thr = self._threshold()
        c = self.st.counters
        c["subproblem1"] += 1
        duals, best, status, failed = [], -np.inf, OPTIMAL, False
        for j in order:
            s = self.sp2.solve(idx, self.V[j])
            c["socp"] += 1
            if s.dual is not None:
                duals.append(s.dual)
            if s.status == INFEASIBLE:
                best, status = np.inf, INFEASIBLE
                break
            if s.status == NUMERICAL_FAILURE:
                failed = True  # another vertex may still decide the combination
                continue
            best = max(best, s.value)
            if best > thr:
                status = ABOVE_BOUND
                break
        if failed and status == OPTIMAL:
            status = NUMERICAL_FAILURE
        if duals:
            self.pool.add(np.array(duals))
        if status in (INFEASIBLE, ABOVE_BOUND) and not self._pool_proves(idx, thr):
            # decided by the solver, not by the support bound (an inexact ray, or the soft finger's
            # upper-bound support): the verifier re-solves this vertex with its own SOCP
            self.st.solver_decided.append({"contacts": list(key), "vertex": int(j),
                                           "value": None if status == INFEASIBLE else float(best)})
        if status == NUMERICAL_FAILURE:
            self.st.unresolved.append(key)
            self.st.solved[key] = np.nan
            return np.nan
        value = best if status == OPTIMAL else np.inf
        self.st.solved[key] = value
        if status == OPTIMAL:
            self.record(key, best)
        return value

    def _pool_proves(self, idx, thr: float) -> bool:
        S = self.pool.combination_sums(np.asarray(idx)[None, :])[0]
        return bool((S * min(thr, self.rho_cap) * (1 + SAFETY) < self.pool.h).any())

    # -- incumbent from a coarse subset ------------------------------------------------------------
    def warm_start(self) -> None:
        """Coarse-to-fine: solve on ~``coarse`` representatives (recursively), then improve locally."""
        p, m = self.problem, self.problem.fingers
        n = p.candidates.n
        target = max(self.coarse, n // 4)
        if n <= max(self.coarse, 2 * m + 2) or target >= n:
            return
        nodes, reps = self.tree.representatives(target)
        sub = GraspProblem(p.candidates.subset(reps), p.wrench_set, m, p.contact, p.name)
        inner = FastSearch(
            sub, tol=self.tol, top=1, criterion=self.criterion, coarse=self.coarse, progress=self.progress,
            stage=f"warm start on {len(reps)} representatives: ",
            pool_memory=self.pool_memory // 2)  # all coarse levels together: one more budget
        inner.pool.add(self.pool.Y)
        try:
            res = inner.run()
        except SearchStopped:  # its incumbent is a combination of this problem too
            for value, combo in inner.st.best:
                self.record(tuple(sorted(int(reps[i]) for i in combo)), value)
            raise
        self.pool.add(inner.pool.Y)  # the coarse duals bound the fine problem too
        self.st.counters["socp"] += inner.st.counters["socp"]
        self.st.counters["warm_start_socp"] = inner.st.counters["socp"]
        if not res:
            return
        combo = tuple(sorted(int(reps[i]) for i in res[0][1]))
        self.solve_exact(combo)
        self.local_search(combo)

    def local_search(self, combo, neighbours: int = 12) -> tuple:
        """First-improvement descent: move one contact at a time to one of its nearest candidates
        (in the tree's feature space), until no move improves rho."""
        X = self.tree_features
        if not hasattr(self, "_knn"):
            k = min(neighbours + 1, len(X))
            self._knn = cKDTree(X).query(X, k=k)[1][:, 1:]
        current, improved = tuple(combo), True
        while improved and np.isfinite(self.st.solved.get(current, np.inf)):
            improved = False
            for f in range(len(current)):
                for cand in self._knn[current[f]]:
                    if cand in current:
                        continue
                    trial = tuple(sorted(current[:f] + (int(cand),) + current[f + 1:]))
                    self.progress.check()
                    if self.solve_exact(trial) < self.st.solved[current] * (1 - 1e-9):
                        current, improved = trial, True
                        break
        return current

    # -- tuple bounding and splitting --------------------------------------------------------------
    def _bound(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(alive mask, lower bound) for tuples T (B, m) of node ids; pruned tuples get bound 0.

        Sums are taken in float32 over maxima rounded up, and the pruning test keeps a relative
        safety margin of 1e-6 beyond ``tol``, so rounding never prunes a tuple it should keep.
        A tuple is pruned when ``min_k S_k / h_k < 1 / thr`` (``thr`` the incumbent's threshold), each
        tuple against the pool in blocks of duals until one prunes it (the compiled
        :func:`.kernels.bound_tuples`)."""
        pool = self.pool
        B = len(T)
        alive, lb = np.ones(B, bool), np.zeros(B)
        if not pool.K:
            return alive, lb
        thr = min(self._threshold(), self.rho_cap)
        cut = np.float32(1 / (thr * (1 + SAFETY)))
        invh = (1 / pool.h).astype(np.float32)
        if T.shape[1] < 4:  # the kernel sums four rows at once: pad with the row of zeros
            T = np.hstack([T, np.full((B, 4 - T.shape[1]), pool.zero_row, T.dtype)])
        bound_tuples(pool._n32, pool.K, invh, np.ascontiguousarray(T), cut, alive, lb)
        return alive, lb

    def _split(self, T: np.ndarray) -> np.ndarray:
        """Split the largest node of every tuple; returns the valid children (canonical order)."""
        tree = self.tree
        return split_tuples(np.ascontiguousarray(T), tree.size, tree.left, tree.right)

    def count_combinations(self, T: np.ndarray) -> float:
        """How many combinations the tuples T stand for: prod over runs of equal nodes of C(size, run)."""
        size = self.tree.size[T].astype(float)

        def choose(s, r):
            out = np.ones_like(s)
            for i in range(int(r.max()) if len(r) else 0):
                out = np.where(r > i, out * (s - i) / (i + 1), out)
            return out

        total, run = np.ones(len(T)), np.ones(len(T))
        for f in range(1, T.shape[1]):
            same = T[:, f] == T[:, f - 1]
            total = np.where(same, total, total * choose(size[:, f - 1], run))
            run = np.where(same, run + 1, 1)
        return float((total * choose(size[:, -1], run)).sum())

    def _leaf_combos(self, T: np.ndarray) -> np.ndarray:
        return np.sort(self.tree.order[self.tree.lo[T]], axis=1)

    # -- main loop ----------------------------------------------------------------------------------
    def run(self, jobs: int = 1) -> list:
        """Returns the certified top-K list [(rho, combo)], best first (empty: infeasible).

        With ``jobs`` > 1 the open tuples, once there are enough of them, are dealt to ``jobs``
        worker processes (joblib), each with a copy of the pool and the incumbent; their pools,
        incumbents and counters are merged (the certificate holds every dual any of them used)."""
        self.stack = [np.zeros((1, self.problem.fingers), np.int64)]
        self._floors = [0.0]
        self.trace_point(force=True)  # the start: nothing found, nothing proved
        self.warm_start()
        if np.isfinite(self.st.incumbent):
            self.st.counters["warm_start_incumbent"] = float(self.st.incumbent)
        if jobs > 1:
            self.depth_first(stop_at=self.frontier_size(jobs))
            if self.stack:
                self.search_in_parallel(np.vstack(self.stack), jobs)
        else:
            self.depth_first()
        self.st.counters["pool"] = self.pool.K
        return list(self.st.best)

    def frontier_size(self, jobs: int) -> int:
        """Hook: the open tuples the depth-first start collects before :meth:`search_in_parallel` deals
        them to ``jobs`` workers (:data:`PARALLEL_SPLIT` per worker process)."""
        return PARALLEL_SPLIT * jobs

    def set_open(self, batches: list) -> None:
        """Hook: make ``batches`` (arrays of tuples) the open batches, none half processed (a worker's share)."""
        self.stack, self._pending = batches, None

    @property
    def between_batches(self) -> bool:
        """Hook: no batch is half processed (:meth:`depth_first` stopped now leaves every open tuple in
        :attr:`stack`)."""
        return self._pending is None

    def open_batches(self) -> list:
        """The open tuple batches: the stack and the batch being processed (the empty ones left out)."""
        return [T for T in [*self.stack, self._pending] if T is not None and len(T)]

    def depth_first(self, stop_at: int | None = None) -> None:
        """Hook: depth-first over the batches of tuples in :attr:`stack`; returns early once the stack
        holds ``stop_at`` tuples."""
        stack = self.stack
        tree = self.tree
        c = self.st.counters
        state = None if self.stage else self._progress_state  # a coarse warm start's counts are not the search's
        if len(self._floors) != len(stack):  # a stack handed in from elsewhere: the least bound last seen
            self._floors = [self._floor] * len(stack)
        floors = self._floors
        while stack:
            if stop_at is not None and sum(map(len, stack)) >= stop_at:
                return
            T = self._pending = stack.pop()
            floor = self._pending_floor = floors.pop()
            if len(T) > BATCH:
                parts = np.array_split(T, -(-len(T) // BATCH))[::-1]
                stack += parts
                floors += [floor] * len(parts)
                self._pending = None
                continue
            c["tuples"] += len(T)
            alive, lb = self._bound(T)
            c["tuples_pruned"] += int((~alive).sum())
            T, lb = T[alive], lb[alive]
            if len(T) == 0:
                continue
            leaf = (tree.left[T] < 0).all(axis=1)
            if leaf.any():
                combos, lbl = self._leaf_combos(T[leaf]), lb[leaf]
                c["leaves"] += len(combos)
                for i in np.argsort(lbl, kind="stable"):
                    self.progress(lambda: f"{self.stage}incumbent {self.st.incumbent * self.progress.value_scale:.6g}, "
                                          f"{c['subproblem1']} solved exactly, pool {self.pool.K}", state)
                    combo = combos[i]
                    # a dual found since this batch was bounded may already prune it
                    S = self.pool.combination_sums(combo[None, :])[0]
                    thr = min(self._threshold(), self.rho_cap)
                    if (S < self.pool.h / (thr * (1 + SAFETY))).any():
                        c["leaves_pruned"] += 1
                        continue
                    self.solve_exact(combo)
                T, lb = T[~leaf], lb[~leaf]
            if len(T):
                order = np.argsort(lb, kind="stable")  # lowest bounds first: chunked, they end on top
                stack.append(self._split(T[order]))
                floors.append(max(floor, float(lb[order[0]]) * (1 - SAFETY)))  # float32 bound arithmetic
            self._pending = None
            self.trace_point()
            self.progress(lambda: f"{self.stage}incumbent {self.st.incumbent * self.progress.value_scale:.6g}, "
                                  f"{sum(self.count_combinations(e) for e in stack):.4g} combinations left, "
                                  f"{c['subproblem1']} solved exactly, pool {self.pool.K}, {c['tuples']} tuples", state)

    def _progress_state(self) -> tuple[float, float | None]:
        """(combinations left, relative gap (incumbent - :meth:`open_lower_bound`) / incumbent), for the bar."""
        left = sum(self.count_combinations(T) for T in self.open_batches())
        rho = self.st.incumbent
        gap = (rho - self.open_lower_bound()) / rho if np.isfinite(rho) and rho > 0 else None
        return left, gap

    def open_lower_bound(self) -> float:
        """A proved lower bound on the optimum while the search is unfinished: the least of the
        incumbent and the bounds of every open tuple (the stack and the batch being processed;
        solved leaves still in it only lower the minimum)."""
        open_ = self.open_batches()
        lb = float(self.st.best[0][0]) if self.st.best else np.inf  # with top K the incumbent is the K-th
        for T in open_:
            for part in np.array_split(T, -(-len(T) // BATCH)):
                alive, b = self._bound(part)  # pruned tuples are above the incumbent
                if alive.any():
                    lb = min(lb, float(b[alive].min()) * (1 - SAFETY))  # float32 bound arithmetic
        return max(lb, 0.0)

    def search_in_parallel(self, tuples: np.ndarray, jobs: int) -> None:
        """Hook: the parallel phase. The open ``tuples`` are dealt to ``jobs`` worker processes (joblib),
        each with a copy of this engine (:func:`_run_part`), and their :class:`PartResult` merged: pools,
        incumbents, counters, solver-decided and unresolved combinations (the certificate holds every
        dual any of them used). A worker stopped early leaves its open tuples in :attr:`stack`, and this
        raises the stop."""
        import tempfile

        import joblib

        from .parallel import cap_workers, processes, run_task, stop_file

        parts = [tuples[i::jobs] for i in range(jobs)]  # interleaved: each part spans the whole order
        self._base_counters = dict(self.st.counters)  # the workers start from these
        with stop_file(tempfile.gettempdir()) as stop, processes(cap_workers(jobs, "search.jobs")) as parallel:
            outs = parallel(joblib.delayed(run_task)(stop, _run_part, self, part) for part in parts)
        self.set_open([])
        stopped = None
        for part in outs:
            self.stack += part.open_tuples
            stopped = stopped or part.stopped
            self.pool.add(part.duals)
            for value, combo in part.best:
                self.record(combo, value)
            for k, v in part.counters.items():
                if isinstance(v, (int, float)) and k != "warm_start_incumbent":
                    self.st.counters[k] = self.st.counters.get(k, 0) + v - self._base_counters.get(k, 0)
            self.st.solver_decided += part.solver_decided
            self.st.unresolved += part.unresolved
            self.st.solved.update(part.solved)
        self.st.counters["jobs"] = jobs
        if stopped == SearchInterrupted.status:  # a stop request reached the workers: their open tuples stay open
            raise SearchInterrupted(f"fast search interrupted ({stop_requested() or 'a worker was signalled'})")
        if stopped:  # a worker passed the deadline: the open tuples of all of them stay open
            raise SearchTimeout("fast search passed its time limit")



def _run_part(engine: "FastSearch", tuples: np.ndarray) -> PartResult:
    """A worker's share of the open tuples (see :meth:`FastSearch.search_in_parallel`)."""
    engine.st.solver_decided, engine.st.unresolved = [], []
    before = set(engine.st.solved)
    engine.set_open([tuples])
    stopped = None
    engine.trace = []  # the parent records its own
    try:
        engine.depth_first()
    except SearchStopped as e:  # the deadline (pickled with the progress object)
        stopped = e.status
    new = {k: v for k, v in engine.st.solved.items() if k not in before}
    return PartResult(list(engine.st.best), engine.pool.Y, dict(engine.st.counters), engine.st.solver_decided,
                      engine.st.unresolved, new, engine.open_batches(), stopped)


def search(problem: GraspProblem, *, tol: float, progress: Progress, criterion: str = "max", top: int = 1,
           jobs: int = 1, engine=None) -> MethodOutcome:
    """The certified search; stopped early (deadline, interrupt) it returns ``stopped`` (the status),
    its incumbent and ``lower_bound`` (:meth:`FastSearch.open_lower_bound`). ``engine``: the class that runs it
    (default :class:`FastSearch`; :class:`rexfs.search.dask_search.DaskSearch` deals its parallel
    phase to Dask)."""
    t0 = time.perf_counter()
    try:
        fs = (engine or FastSearch)(problem, tol=tol, top=top, progress=progress, criterion=criterion)
    except SearchStopped as e:  # while building the tree or the pool
        return MethodOutcome(np.inf, [], [], {"socp": 0, "lp": 0, "combinations": problem.combinations},
                             time.perf_counter() - t0, e.status, str(e))
    stopped = None
    try:
        best = fs.run(jobs)
    except SearchStopped as e:
        stopped, best = e, list(fs.st.best)
        fs.st.counters["pool"] = fs.pool.K
    c = fs.st.counters
    c["combinations"] = comb(problem.candidates.n, problem.fingers)
    out = MethodOutcome(np.inf, [], fs.st.unresolved, c, engine=fs)
    if best:
        rho = best[0][0]
        out.best, out.ties, out.ranked = rho, [combo for v, combo in best if within(v, rho, tol)], best
    if stopped is not None:
        out.stopped, out.message, out.lower_bound = stopped.status, str(stopped), fs.open_lower_bound()
        fs.trace_point(force=True, lower=out.lower_bound)
    else:  # finished: the optimum is proved (no grasp at all: the bound is infinite)
        fs.trace_point(force=True, lower=best[0][0] if best else np.inf)
    out.trace = list(fs.trace)
    out.search_time = time.perf_counter() - t0
    return out
