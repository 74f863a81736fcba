"""One search split across Dask workers (:mod:`rexfs.search.dask_search`): the same status, rho and
contacts as the search in one process, a certificate that ``rexfs verify`` accepts, and the same
certified optimum when a worker is killed (SIGKILL) while it runs a unit of the search."""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import pytest

from rexfs.cli import main
from rexfs.config.search import load_config
from rexfs.jobs.search import run_search
from rexfs.search import dask_search
from rexfs.search.verify import verify_dir

PRISM = """name = "{name}"
[object]
type = "paper_prism"
[sampling]
cells = [{a}, {b}]
[task]
type = "paper_box"
[grasp]
fingers = {m}
mu = 0.3
[output]
plot = false
"""


def config(tmp_path, a, b, m):
    path = tmp_path / f"prism{a}x{b}m{m}.toml"
    path.write_text(PRISM.format(name=path.stem, a=a, b=b, m=m))
    return path


def answer(folder) -> tuple:
    doc = json.loads((folder / "result.json").read_text())
    return doc["status"], doc["rho"], doc["contacts"], doc["counters"]


@pytest.fixture
def small_units(monkeypatch):
    """Deal the search out after a few tuples and end every unit after its first batch, so that
    these small instances run on the workers and their open tuples are dealt again and again
    (threaded workers share these constants)."""
    monkeypatch.setattr(dask_search, "FRONTIER", 4)
    monkeypatch.setattr(dask_search, "SLICE", 0.0)


@pytest.fixture(scope="module")
def threads():
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        yield client


@pytest.mark.parametrize("a, b, m", [(5, 2, 3), (4, 2, 4)])
def test_same_certified_optimum_as_one_process(tmp_path, threads, small_units, a, b, m):
    cfg = load_config(config(tmp_path, a, b, m))
    run_search(cfg, tmp_path / "one", quiet=True)
    run_search(cfg, tmp_path / "dask", quiet=True, dask=threads)
    status, rho, contacts, counters = answer(tmp_path / "dask")
    status1, rho1, contacts1, _ = answer(tmp_path / "one")
    assert status == status1 == "optimal" and contacts == contacts1 and rho == pytest.approx(rho1, rel=1e-9)
    assert counters["dask_workers"] == 2 and counters["dask_units"] > 2 * 2  # dealt, and dealt again
    rep = verify_dir(tmp_path / "dask")
    assert rep.ok, rep.problems


def test_a_unit_whose_search_has_ended_does_nothing_and_a_none_return_is_dealt_again(tmp_path, threads, small_units,
                                                                                     monkeypatch):
    """Dask recomputes a lost result that a future still wants, also after its search has ended and
    unregistered its engine: such a unit returns None at once (no error on the worker). The driver deals
    a None unit's tuples again: here the first units return None, and the search still ends with the
    certified optimum of one process."""
    import numpy as np

    assert threads.submit(dask_search._run_unit, "rexfs-search-ended", np.zeros((1, 3), np.int64),
                          np.zeros((0, 6)), pure=False).result() is None
    # Dask pickles a task's function by value: its state lives in the module (threaded workers: this
    # process's), the original under another name (by reference, "_run_unit" would be the stand-in)
    monkeypatch.setattr(dask_search, "_test_calls", [], raising=False)
    monkeypatch.setattr(dask_search, "_test_real_unit", dask_search._run_unit, raising=False)

    def first_ones_not_run(key, tuples, duals):
        dask_search._test_calls.append(len(tuples))
        return None if len(dask_search._test_calls) <= 3 else dask_search._test_real_unit(key, tuples, duals)

    monkeypatch.setattr(dask_search, "_run_unit", first_ones_not_run)
    cfg = load_config(config(tmp_path, 5, 2, 3))
    run_search(cfg, tmp_path / "one", quiet=True)
    run_search(cfg, tmp_path / "dask", quiet=True, dask=threads)
    status, rho, contacts, counters = answer(tmp_path / "dask")
    status1, rho1, contacts1, _ = answer(tmp_path / "one")
    calls = dask_search._test_calls
    assert len(calls) > 3 and counters["dask_units"] == len(calls)
    assert status == status1 == "optimal" and contacts == contacts1 and rho == pytest.approx(rho1, rel=1e-9)
    rep = verify_dir(tmp_path / "dask")
    assert rep.ok, rep.problems


def test_workers_that_never_get_the_engine_end_the_search_with_an_error_not_a_spin(tmp_path, threads, small_units,
                                                                                   monkeypatch):
    """Every unit returning None (no worker holds the engine) is re-dealt only so often: then one error."""
    monkeypatch.setattr(dask_search, "NOT_RUN_LIMIT", 3)
    monkeypatch.setattr(dask_search, "_run_unit", lambda key, tuples, duals: None)
    cfg = load_config(config(tmp_path, 5, 2, 3))
    with pytest.raises(RuntimeError, match="never received its engine"):
        run_search(cfg, tmp_path / "dask", quiet=True, dask=threads)
    assert not (tmp_path / "dask").exists()  # no half-written run folder


def test_a_unit_outliving_its_search_neither_waits_forever_nor_writes(threads, monkeypatch):
    """Dask does not stop a cancelled unit that is already running: its next exchange finds the
    search's shared incumbent deleted (here: a name never set, as Dask sees a deleted one), waits
    ``LOCK_WAIT`` at most (a ``get`` without a timeout would block that worker thread for good),
    changes nothing and returns."""
    from dask.distributed import Lock, Variable

    monkeypatch.setattr(dask_search, "LOCK_WAIT", 0.2)
    engine = type("Engine", (), {})()
    engine.st = type("St", (), {"best": [(1.0, (0, 1, 2))]})()
    engine.record = lambda combo, value: pytest.fail("merged a deleted incumbent")
    name = f"rexfs-test-{time.monotonic_ns()}"
    shared = dask_search._Shared(Variable(name, client=threads), Lock(f"{name}-lock"))
    unit = threading.Thread(target=shared.exchange, args=(engine,), daemon=True)
    unit.start()
    unit.join(timeout=5)
    assert not unit.is_alive()  # returned, not waiting
    assert engine.st.best == [(1.0, (0, 1, 2))]
    with pytest.raises(TimeoutError):  # nothing was written either
        Variable(name, client=threads).get(timeout=0.1)


@pytest.mark.parametrize("workers", [2, 1])
def test_a_killed_worker_still_ends_with_the_certified_optimum(tmp_path, monkeypatch, workers):
    """One of two workers, or the only one: its nanny restarts it, and the new process, which has
    never seen the search, must be handed the engine the units start from."""
    from rexfs.experiments.runner import dask_client

    monkeypatch.setattr(dask_search, "FRONTIER", 4)  # the driver's constants: deal early
    cfg = load_config(config(tmp_path, 7, 3, 3))
    run_search(cfg, tmp_path / "one", quiet=True)
    killed = {}
    client, cluster = dask_client(None, workers)  # the cluster of --dask-local N
    with cluster, client:
        pids = client.run(os.getpid)

        def kill_first_busy_worker():  # SIGKILL a worker as soon as it runs a unit of the search
            while not killed.get("stop"):
                busy = [w for w, keys in client.processing().items() if any("_run_unit" in str(k) for k in keys)]
                if busy:
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    killed["at"] = time.monotonic()
                    return
                time.sleep(0.01)

        killer = threading.Thread(target=kill_first_busy_worker)
        killer.start()
        try:
            run_search(cfg, tmp_path / "dask", quiet=True, dask=client)
        finally:
            killed["stop"], done = True, time.monotonic()
            killer.join()
    assert killed.get("at", done) < done  # the worker died while the search was running
    status, rho, contacts, counters = answer(tmp_path / "dask")
    status1, rho1, contacts1, _ = answer(tmp_path / "one")
    assert status == status1 == "optimal" and contacts == contacts1 and rho == pytest.approx(rho1, rel=1e-9)
    assert counters["dask_units"] > 0
    rep = verify_dir(tmp_path / "dask")
    assert rep.ok, rep.problems


def test_cli_errors_are_one_line(tmp_path, capsys, monkeypatch):
    from rexfs.experiments import runner

    monkeypatch.setattr(runner, "DASK_CONNECT_TIMEOUT", 0.5)
    path = config(tmp_path, 4, 2, 3)
    assert main(["run", str(path), "--out", str(tmp_path / "a"), "--dask", "tcp://127.0.0.1:9", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--dask" in err[0] and "cannot reach" in err[0]
    monkeypatch.setitem(__import__("sys").modules, "dask.distributed", None)  # as if Dask were not installed
    assert main(["run", str(path), "--out", str(tmp_path / "b"), "--dask-local", "2", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rexfs[dask]" in err[0] and "--dask-local" in err[0]
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
