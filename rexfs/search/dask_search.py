"""One certified search split across the workers of a Dask cluster (``rexfs run CONFIG --dask ADDRESS``).

The driver (this process) runs :class:`~rexfs.search.fast.FastSearch` as usual -- the warm start, then
depth-first steps until the open tuples are enough to deal -- and :meth:`DaskSearch.search_in_parallel`
deals the open tuples out as *work units*: interleaved parts of the frontier, each one Dask task
(:func:`_run_unit`) running the same depth-first search for a *slice* of ``SLICE`` seconds and
returning what it found (a :class:`UnitResult`: the incumbents, the duals its exact solves added to its
pool, the combinations decided by the solver, the unresolved ones, its counters) and the tuples it left
open. :class:`DaskSearch` changes the fast search only through its hooks (see
:class:`~rexfs.search.fast.FastSearch`).
The duals travel as increments: a unit is handed the driver's pool and adds only the rows its
worker has not seen (the driver's pool only grows), and returns only the duals its worker found
that the driver did not have yet.
The driver merges every return into its own engine -- the one the certificate reads
(:func:`rexfs.search.certificate.build_certificate`: every dual any unit pruned with, every
solver-decided combination) -- and deals the open tuples out again, in as many parts as keep
``2 x workers`` units in flight: dynamic load balancing, no unit longer than a slice, no worker idle
while work is open.

The warm start (its coarse search on a few hundred representatives included) runs in the driver, while
the workers load the engine. Dealing the coarse search out too (tried, and measured) saved the workers'
wait but made the whole search slower: its units, each missing the others' latest duals, solved more
coarse combinations, and all their duals joined the fine pool (at n = 2000, 4 fingers: pool 3600 duals
instead of 3000, 14 % more bound blocks in all, the 2-worker search 29.1 s against 26.5 s, medians of 3).

The incumbent is shared as it improves through Dask's own coordination primitives: a
``distributed.Variable`` holds the best [(rho, contacts)] list; every unit reads it when it starts
and every ``POLL`` seconds (at the search's progress hook), and publishes an improvement under a
``distributed.Lock`` (read, merge, write: the shared value only decreases). Pool duals flow back
through the driver: each unit starts with the driver's merged pool. A stale read only prunes less:
every tuple a unit prunes has a bound above a value that some combination attains, proved by duals
its return carries.

A worker keeps its own engine per search (one copy per thread of the engine the driver sent): later
units on it reuse its solved combinations and duals. The driver sends the engine as it was before
the warm start, while it runs the warm start, as a Dask worker plugin
(:class:`~rexfs.search._dask_engine.EnginePlugin`): the scheduler hands it to every worker, also to
those that join or restart later, and a unit carries no data dependency, so Dask runs it on
whichever worker thread is free.

Fault tolerance: Dask reruns the units of a lost worker elsewhere; a unit is a pure function of its
tuples up to how much it prunes (the incumbent and duals it meets), and every return carries all the
duals its engine found that the driver's pool did not yet hold when the unit was dealt, and all its
solver-decided combinations, so the merged certificate holds the evidence of every unit even when an
earlier return on the same worker died with it. The driver releases a unit's future as soon as it has
merged its return: a merged future still referenced (until the garbage collector frees it) is one Dask
recomputes when its worker dies (the bench's SIGKILL at n = 2000 once had four of them recomputed, units
of a search that had already ended and unregistered its engine). Such a unit, finding no engine
under its search's key, returns None at once; a None return is dealt again, so none goes unsearched
(``NOT_RUN_LIMIT`` of them per worker thread, then a RuntimeError: workers that never got the engine).
"""

from __future__ import annotations

import copy
import threading
import time
import uuid
from contextlib import nullcontext
from dataclasses import dataclass
from functools import partial

import numpy as np

from ..errors import InputError
from . import fast
from .progress import Progress, SearchStopped

SLICE = 2.0  # seconds a unit searches before it returns its open tuples to be dealt again
POLL = 0.5  # seconds between reads of the shared incumbent (units and driver)
LOCK_WAIT = 1.0  # seconds a unit waits to publish an incumbent (the driver merges its return anyway)
FRONTIER = 256  # open tuples per unit before the driver deals the search out
UNITS_PER_WORKER = 2  # units in flight per worker thread (one running, one queued)
NOT_RUN_LIMIT = 50  # units per worker thread that may return None (no engine on the worker) before it is an error


def workers(client) -> int:
    """The worker threads of the cluster (what a search is split across)."""
    return int(sum(client.nthreads().values()))


@dataclass
class UnitResult:
    """What one work unit (:func:`_run_unit`) hands back to the driver (:meth:`DaskSearch.merge`). The
    duals, solver-decided and unresolved combinations are all those of its worker thread's engine, not
    only this unit's (see :func:`_run_unit`)."""

    best: list  # the engine's best list [(value, combo)]
    duals: np.ndarray  # the duals the engine found that the driver's pool did not hold when the unit was dealt
    counters: dict  # counter increments during this unit
    solver_decided: list  # the combinations the solver decided, as SearchState.solver_decided
    unresolved: list  # the combinations whose solver failed
    solved: dict  # combo -> value, the combinations this unit solved exactly
    open_tuples: np.ndarray  # the tuples it left open at the end of its slice, the top of its stack first


class DaskSearch(fast.FastSearch):
    """:class:`~rexfs.search.fast.FastSearch` whose parallel phase runs on the Dask ``client``'s workers."""

    def __init__(self, problem, *, client, **kwargs):
        self.client = client
        super().__init__(problem, **kwargs)

    def __getstate__(self):  # the workers' copies carry no client
        return {k: v for k, v in self.__dict__.items() if k not in ("client", "_sending")}

    def run(self, jobs: int = 1) -> list:
        """Sends every worker a copy of this engine as it is before the warm start (a small pool: quick
        to load), while the driver runs the warm start; each worker's first unit adds the duals the
        driver's pool gained since.

        The copy is a worker plugin, registered from a thread: the scheduler keeps it and hands it to
        every worker, those that join or restart later included. Not scattered data (Dask's memory
        manager kept one replica, which a killed worker took with it), nor a task's result (the units
        depending on it queued on the worker holding it, and the other worker started only once work
        stealing moved one, 0.4-1.6 s later at n = 2000; a copy pinned to each worker was never
        recomputed once its worker died). The driver's numpy runs on one BLAS thread: otherwise the
        idle BLAS threads spin-wait after every small product of the pool, on the workers' cores
        (measured: ten times the product's own CPU)."""
        snapshot = copy.deepcopy(self)
        snapshot._driver_duals = snapshot.pool.K  # how many of the driver's duals (its first rows) it has
        snapshot._own = snapshot.pool.Y[:0]  # the duals the copy will find itself
        from ._dask_engine import EnginePlugin

        self.key = f"rexfs-search-{uuid.uuid4().hex}"  # the plugin's, the shared incumbent's and its lock's name
        self._sending = _Sending(self.client, EnginePlugin(snapshot), self.key)
        try:
            with _one_blas_thread():
                return super().run(jobs)
        finally:
            self._sending.join()  # a registration that failed raises here
            self.client.unregister_worker_plugin(self.key)  # the workers drop their engines

    def frontier_size(self, jobs: int) -> int:
        """Deals as soon as the frontier holds ``FRONTIER`` tuples per unit: a depth-first stack rarely
        grows to the size the worker processes of one machine wait for."""
        return FRONTIER * jobs

    def search_in_parallel(self, tuples: np.ndarray, jobs: int) -> None:
        """The parallel phase on the cluster: ``jobs`` units first, then each return merged
        (:meth:`merge`) and its open tuples dealt again, until none is open (module docstring)."""
        from distributed import Lock, Variable, wait

        client, key = self.client, self.key
        shared = _Shared(Variable(key, client=client), Lock(f"{key}-lock"))
        shared.var.set(_encode(self.st.best))
        self._sending.join()  # every worker holds the engine
        target = UNITS_PER_WORKER * workers(client)
        running: dict = {}  # future -> its tuples (open until it returns)
        c = self.st.counters
        c["dask_workers"], c["dask_units"] = workers(client), 0

        def deal(T, parts):
            for i in range(min(parts, len(T))):
                fut = client.submit(_run_unit, key, T[i::parts], self.pool.Y, pure=False)
                running[fut] = T[i::parts]
                c["dask_units"] += 1

        deal(tuples, jobs)
        try:
            while running:
                try:
                    done, _ = wait(list(running), timeout=POLL, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    done = ()
                self.progress(lambda: f"incumbent {self.st.incumbent * self.progress.value_scale:.6g}, "
                                      f"{len(running)} units on {c['dask_workers']} Dask workers, pool {self.pool.K}")
                for fut in done:
                    tuples = running.pop(fut)
                    out = fut.result()
                    fut.release()  # now: a reference left to the garbage collector keeps it wanted
                    if out is not None:
                        open_ = self.merge(out)
                    else:  # not run: dealt again (a worker that never gets the engine: an error)
                        open_, c["dask_units_not_run"] = tuples, c.get("dask_units_not_run", 0) + 1
                        if c["dask_units_not_run"] > NOT_RUN_LIMIT * c["dask_workers"]:
                            raise RuntimeError(f"{c['dask_units_not_run']} units of the search ran on Dask workers "
                                               "that never received its engine (the worker plugin)")
                    deal(open_, max(1, target - len(running)))
                shared.exchange(self)
        except SearchStopped:  # the deadline or an interrupt: every unit still out stays open
            self.set_open(list(running.values()))
            raise
        finally:
            client.cancel(list(running))
            if not running:  # units still running after a stop read the variable once more: deleted, each
                shared.var.delete()  # would wait LOCK_WAIT s and the scheduler log a timeout; the cluster drops it

    def merge(self, unit: UnitResult) -> np.ndarray:
        """One unit's return into this engine; returns its open tuples."""
        self.pool.add(unit.duals)
        for value, combo in unit.best:
            self.record(combo, value)
        for k, v in unit.counters.items():
            self.st.counters[k] = self.st.counters.get(k, 0) + v
        known = {(tuple(e["contacts"]), e["vertex"]) for e in self.st.solver_decided}
        self.st.solver_decided += [e for e in unit.solver_decided if (tuple(e["contacts"]), e["vertex"]) not in known]
        have = set(self.st.unresolved)
        self.st.unresolved += [t for t in dict.fromkeys(unit.unresolved) if t not in have]
        self.st.solved.update(unit.solved)
        return unit.open_tuples


class _Shared:
    """The shared incumbent: a ``distributed.Variable`` holding the best list, written under a lock."""

    def __init__(self, var, lock):
        self.var, self.lock = var, lock

    def exchange(self, engine) -> None:
        """Merge the shared list into ``engine``'s; publish the union when ``engine`` knows more. A unit
        still running once its search has ended (cancelled: Dask does not stop a running task) finds
        the variable deleted: it waits ``LOCK_WAIT`` seconds for it, not forever, and merges nothing."""
        try:
            shared = _decode(self.var.get(timeout=LOCK_WAIT))
        except TimeoutError:
            return
        for value, combo in shared:
            engine.record(combo, value)
        if set(engine.st.best) <= set(shared) or not self.lock.acquire(timeout=LOCK_WAIT):
            return
        try:
            for value, combo in _decode(self.var.get(timeout=LOCK_WAIT)):
                engine.record(combo, value)
            self.var.set(_encode(engine.st.best))
        except TimeoutError:  # deleted meanwhile: the search has ended
            pass
        finally:
            self.lock.release()


def _encode(best) -> list:  # msgpack holds lists, not tuples
    return [[float(v), [int(i) for i in combo]] for v, combo in best]


def _decode(data) -> list:
    return [(float(v), tuple(int(i) for i in combo)) for v, combo in data]


class _SliceProgress(Progress):
    """A unit's progress hook: exchanges the incumbent every ``POLL`` seconds and ends the slice
    (:class:`SliceOver`) between two batches once ``SLICE`` seconds have passed."""

    def __init__(self, engine, shared: _Shared):
        super().__init__("dask unit", False)
        self.engine, self.shared = engine, shared
        self.end = self.next_poll = time.monotonic()
        self.end += SLICE

    def __call__(self, message_fn, state=None) -> None:
        now = time.monotonic()
        if now >= self.next_poll:
            self.shared.exchange(self.engine)
            self.next_poll = now + POLL
        if now >= self.end and self.engine.between_batches:  # nothing half done
            raise SliceOver


class SliceOver(SearchStopped):
    """A unit's slice ended; its open tuples go back to the driver."""


def _run_unit(key: str, tuples: np.ndarray, duals: np.ndarray) -> UnitResult | None:
    """One work unit on a worker: its :class:`UnitResult` after at most one slice of the depth-first
    search from ``tuples``; None, having done nothing, when this worker holds no engine under ``key``
    (the driver deals a None unit's tuples again: a unit never ends a search's tuples without searching
    them).

    The duals, solver-decided and unresolved combinations are all those of this thread's engine, not
    only this unit's: a later unit may prune with an earlier one's duals (or skip its solved
    combinations), and the earlier return may be lost with the worker and recomputed elsewhere."""
    from distributed import Lock, Variable, get_worker

    plugin = get_worker().plugins.get(key)
    if plugin is None:  # its search has ended (Dask recomputing a lost result nobody waits for)
        return None
    local = plugin.copy_for(threading.get_ident())
    new = duals[local._driver_duals:]  # the driver's pool only grows: its first rows are known here
    local.pool.add(new)
    local._driver_duals = len(duals)
    if len(local._own) and len(new):  # the driver has merged these: later returns need not carry them
        local._own = local._own[(local._own @ new.T).max(axis=1) <= fast.SAME_DUAL]
    shared = _Shared(Variable(key), Lock(f"{key}-lock"))
    local.progress = _SliceProgress(local, shared)
    shared.exchange(local)
    before, solved0 = dict(local.st.counters), set(local.st.solved)
    local.set_open([tuples])
    K0 = local.pool.K
    try:
        local.depth_first()
        open_ = tuples[:0]
    except SliceOver:  # raised between batches: the stack holds every open tuple
        open_ = np.vstack(local.stack[::-1]) if local.stack else tuples[:0]  # the top of the stack first
    counters = {k: v - before.get(k, 0) for k, v in local.st.counters.items() if isinstance(v, (int, float))}
    solved = {k: v for k, v in local.st.solved.items() if k not in solved0}
    local._own = np.vstack([local._own, local.pool.Y[K0:]])
    return UnitResult(list(local.st.best), local._own, counters, list(local.st.solver_decided),
                      list(local.st.unresolved), solved, open_)


class _Sending(threading.Thread):
    """Registers the worker ``plugin`` under ``name`` on every worker while the driver goes on;
    :meth:`join` re-raises what the registration raised."""

    def __init__(self, client, plugin, name: str):
        super().__init__(daemon=True)
        self.client, self.plugin, self.name, self.error = client, plugin, name, None
        self.start()

    def run(self) -> None:
        try:
            self.client.register_plugin(self.plugin, name=self.name)
        except BaseException as e:  # noqa: BLE001 -- handed to the driver at join
            self.error = e

    def join(self, timeout=None) -> None:
        super().join(timeout)
        if self.error is not None:
            raise self.error


def _one_blas_thread():
    """numpy's BLAS limited to one thread in this process (a no-op without threadpoolctl)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # installed without the dask extra: the search is the same, the driver slower
        return nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def search(problem, *, client, tol: float, progress: Progress, criterion: str = "max", top: int = 1):
    """:func:`rexfs.search.fast.search` with its parallel phase on the Dask ``client``'s workers
    (the same certified answer and certificate); ``counters`` gain ``dask_workers`` and ``dask_units``."""
    n = workers(client)
    if n < 1:
        raise InputError("the Dask cluster has no workers", field="--dask")
    out = fast.search(problem, tol=tol, progress=progress, criterion=criterion, top=top,
                      jobs=max(2, UNITS_PER_WORKER * n), engine=partial(DaskSearch, client=client))
    out.counters.setdefault("dask_workers", n)  # also when the search ended before dealing any unit
    out.counters.setdefault("dask_units", 0)
    return out
