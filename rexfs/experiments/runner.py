"""Batch runs, parameter sweeps and the parallel experiment runner.

A *run* is one resolved config document (every relative path made absolute) with a stable id: the
first 12 hex digits of the SHA-256 of its canonical JSON. Its folder ``<name>-<id>`` holds
``config.toml`` (the resolved config), ``result.json`` and the plots (a timed-out run's anytime
result included), or ``error.json`` (status, message, traceback) when it failed. Each run folder is
written into a temporary sibling and renamed into place as a whole (:func:`rexfs.io.staged_folder`).

A *sweep* file names a base config and a grid::

    base = "case.toml"              # relative to the sweep file
    name = "table1"                 # optional; default: the sweep file's stem
    [grid]                          # Cartesian product over dotted config fields
    "grasp.mu" = [0.1, 0.3, 0.5]
    "grasp.fingers" = [2, 3]
    [[cases]]                       # optional explicit list; each case is combined with the grid
    "object.type" = "paper_case1"

Before any run, every document is validated by its job's parser (an unknown grid key or a bad
value: :class:`InputError`, exit 2) and every run name must be a plain folder name (never a path).
Running a sweep again skips the runs whose ``result.json`` exists (same id = same resolved config),
saying so on stderr, redoes failed ones (errors, timeouts, ...) only with ``retry_failed`` and every
one with ``rerun``; an interrupted run is always run again. Runs execute in parallel with joblib
(processes, :mod:`rexfs.search.parallel`) on one machine or through joblib's Dask backend on a
``dask.distributed`` cluster; a run's result does not depend on where it ran. A worker whose main
process died (even by ``kill -9``) exits within a fraction of a second, idle or not, deleting the
staged folder of its run. A stop request (SIGINT / SIGTERM in the CLI) starts no further run; the runs
in progress, in every worker, write their anytime result (status ``interrupted``); the runs not started
get an index row of status ``interrupted`` and no folder. ``index.csv`` (one row per run: the grid
fields by dotted name, status, rho, wall time, folder) is rewritten after every finished run, merged
under a file lock with the rows other sweeps wrote into the same folder.
"""

from __future__ import annotations

import copy
import csv
import fcntl
import hashlib
import io
import itertools
import json
import shutil
import signal
import sys
import threading
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from ..config.common import resolve_paths  # also imported from here by scripts and tests
from ..errors import InputError
from ..io import read_json, staged_folder, write_json_atomic, write_text_atomic
from ..reporters import ProgressBar
from ..status import ERROR, FAILED, INTERRUPTED

DASK_SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")
DASK_CONNECT_TIMEOUT = 5.0  # seconds to reach a scheduler before giving up
# Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536; an explicit threshold turns off glibc's
# dynamic mmap threshold, so every large numpy temporary is mapped and zeroed anew: the fast search's
# tuple bounds ran 1.7x slower (CPU) in such a process. The local cluster's workers keep glibc's default.
LOCAL_WORKER_ENV = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


# --------------------------------------------------------------------------------------------------
# run specifications


@dataclass(frozen=True)
class RunSpec:
    """One run: its resolved config document, the values it varies, and its stable id."""

    name: str
    document: dict
    fields: dict = field(default_factory=dict)
    source: str = ""

    @property
    def run_id(self) -> str:
        return run_id(self.document)

    @property
    def folder_name(self) -> str:
        return f"{self.name}-{self.run_id}"


def run_id(document: dict) -> str:
    canon = json.dumps(document, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(canon.encode()).hexdigest()[:12]


def _load_toml(path: Path, source: str | None = None) -> dict:
    from ..config.common import read_toml

    try:
        return read_toml(path)
    except InputError as e:
        raise InputError.every(InputError(p.detail, source=source or str(path), field=p.field)
                               for p in e.problems) from None


def set_dotted(document: dict, dotted: str, value, *, source: str) -> None:
    parts = dotted.split(".")
    if not all(parts):
        raise InputError(f"bad field name {dotted!r}", source=source, field=f"grid.{dotted}")
    t = document
    for p in parts[:-1]:
        nxt = t.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise InputError(f"{p!r} is not a table", source=source, field=f"grid.{dotted}")
        t = nxt
    t[parts[-1]] = value


def specs_from_configs(paths) -> list[RunSpec]:
    """Config files and folders (every ``*.toml`` below, sorted) -> run specs. Sweep files found in a
    folder are skipped (and counted on stderr); a sweep file named explicitly is an error."""
    from ..config.sweep import is_sweep, refuse_sweep

    files = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.rglob("*.toml"))
            if not found:
                raise InputError("no .toml configs in this folder", source=str(p))
            files += [(f, True) for f in found]
        else:
            files.append((p, False))
    specs, skipped = [], 0
    for f, in_folder in files:
        doc = _load_toml(f)
        if in_folder and is_sweep(doc):
            skipped += 1
            continue
        refuse_sweep(doc, str(f))
        doc = resolve_paths(doc, f.parent)
        name = doc.get("name", f.stem)
        specs.append(RunSpec(str(name), doc, {}, str(f)))
    if skipped:
        print(f"rexfs: skipped {skipped} sweep file(s) (run them with rexfs sweep)", file=sys.stderr)
    if not specs:
        raise InputError("no configs to run (only sweep files)", source=", ".join(map(str, paths)))
    return specs


def expand_sweep(path) -> tuple[str, list[RunSpec]]:
    """A sweep file (:mod:`rexfs.config.sweep`) -> (sweep name, run specs in grid order)."""
    from ..config.sweep import parse_sweep

    path = Path(path)
    src = str(path)
    sweep = parse_sweep(_load_toml(path), src)
    base_path = path.parent / sweep.base
    base = resolve_paths(_load_toml(base_path, source=f"{src}: base"), base_path.parent)
    grid, cases = sweep.grid, sweep.cases
    name = sweep.name if sweep.name is not None else path.stem
    keys = list(grid)
    specs = []
    for case in cases:
        for values in itertools.product(*(grid[k] for k in keys)):
            doc = copy.deepcopy(base)
            fields = {}
            for k, v in list(case.items()) + list(zip(keys, values)):
                set_dotted(doc, k, v, source=src)
                fields[k] = v
            doc["name"] = name
            specs.append(RunSpec(name, doc, fields, src))
    return name, specs


# --------------------------------------------------------------------------------------------------
# executing one run (in a worker process)


def _toml_text(doc: dict) -> str:
    import tomli_w

    return tomli_w.dumps(doc)


def _parse(spec: RunSpec, source: str | None = None, base_dir: Path | None = None):
    """(job kind, the spec's document through its parser: what a run consumes); InputError when invalid."""
    from ..jobs import job_of

    source = source or spec.source
    job = job_of(spec.document, source)
    return job, job.parse(spec.document, source, base_dir or Path(source).parent, name=spec.name)


def validate_specs(specs: list[RunSpec]) -> None:
    """Before any run: every run name is a plain folder name, every document parses."""
    from ..io import check_folder_name

    for s in specs:
        check_folder_name(s.name, source=s.source)
        try:
            _parse(s)
        except InputError as e:
            fields = "" if not s.fields else " (run " + ", ".join(f"{k} = {v!r}" for k, v in s.fields.items()) + ")"
            raise e.located(s.source, fields) from None


NOT_STARTED = "not started: the batch was stopped first"


def not_started(spec: RunSpec) -> dict:
    """The index row of a run a stop request kept from starting (no folder)."""
    return {"run_id": spec.run_id, "folder": "", **spec.fields, "status": INTERRUPTED, "rho": None, "wall_s": None,
            "contacts": "", "message": NOT_STARTED}


def execute(spec: RunSpec, out_dir: str, timeout: float | None = None) -> dict:
    """Run one spec into ``out_dir/<folder>`` (staged, replaced as a whole); never raises for a
    failed run (writes error.json). ``timeout``: the run's anytime result is written at the deadline.
    After a stop request (:func:`rexfs.stopping.request_stop`) it starts nothing (:func:`not_started`)."""
    from ..search.parallel import removed_if_orphaned
    from ..stopping import stop_requested, time_limit

    if stop_requested() is not None:
        return not_started(spec)
    final = Path(out_dir) / spec.folder_name
    source = str(final / "config.toml")
    t0 = time.perf_counter()
    row = {"run_id": spec.run_id, "folder": spec.folder_name, **spec.fields}
    extra = {"run_id": spec.run_id, "fields": spec.fields}
    deadline = None if timeout is None else time.monotonic() + timeout
    with staged_folder(final, field="run folder") as folder, removed_if_orphaned(folder):
        write_text_atomic(folder / "config.toml", _toml_text(spec.document))
        try:
            with time_limit(deadline):
                job, parsed = _parse(spec, source, base_dir=final)
                doc = job.run(parsed, folder, progress=False, deadline=deadline, extra=extra).to_dict()
            row.update(status=doc["status"], rho=doc.get("rho"), wall_s=time.perf_counter() - t0,
                       contacts=" ".join(map(str, doc.get("contacts", []))), message=doc.get("message", ""))
        except Exception as e:  # a failed run never aborts the sweep
            status = ERROR
            row.update(status=status, rho=None, wall_s=time.perf_counter() - t0, contacts="", message=str(e))
            write_json_atomic(folder / "error.json", {"run_id": spec.run_id, "status": status, "message": str(e),
                                                      "type": type(e).__name__, "traceback": traceback.format_exc()})
    return row


def _previous(spec: RunSpec, out: Path) -> dict | None:
    """The row of a finished earlier run of the same spec (result.json), or of a failed one."""
    folder = out / spec.folder_name
    res, err = folder / "result.json", folder / "error.json"
    row = {"run_id": spec.run_id, "folder": spec.folder_name, **spec.fields}
    if res.exists():
        try:
            doc = read_json(res)
        except InputError:  # damaged or ambiguous: run it again
            return None
        if isinstance(doc, dict) and doc.get("run_id") == spec.run_id:
            if doc.get("status") == INTERRUPTED:  # stopped on request, not an outcome: run it again
                return None
            return row | {"status": doc["status"], "rho": doc.get("rho"), "wall_s": doc.get("timings", {}).get("wall"),
                          "contacts": " ".join(map(str, doc.get("contacts", []))), "message": doc.get("message", ""),
                          "_failed": doc["status"] in FAILED}
    if err.exists():
        try:
            e = read_json(err)
        except InputError:
            return None
        if not isinstance(e, dict):
            return None
        return row | {"status": e.get("status", ERROR), "rho": None, "wall_s": None, "contacts": "",
                      "message": e.get("message", ""), "_failed": True}
    return None


# --------------------------------------------------------------------------------------------------
# the runner


INDEX_FIXED = ["run_id", "status", "rho", "wall_s", "contacts", "folder", "message"]


def write_index(out: Path, rows: list[dict], grid_keys: list[str]) -> None:
    """Write ``index.csv``: these rows, merged (under an exclusive lock on ``.index.lock``) with the
    rows of other runs already in the file -- another sweep into the same folder keeps its rows;
    a row of the same run_id is replaced. Columns: run_id, every grid field of either, the rest."""
    with open(out / ".index.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            old_rows, old_keys = _read_index(out / "index.csv")
            mine = {r["run_id"] for r in rows}
            keep = [r for r in old_rows if r.get("run_id") not in mine]
            keys = list(dict.fromkeys([*old_keys, *grid_keys]))
            buf = io.StringIO()
            w = csv.DictWriter(buf, fieldnames=["run_id", *keys, *INDEX_FIXED[1:]], extrasaction="ignore")
            w.writeheader()
            for r in [*keep, *rows]:
                w.writerow({k: ("" if v is None else v) for k, v in r.items()})
            write_text_atomic(out / "index.csv", buf.getvalue())
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _read_index(path: Path) -> tuple[list[dict], list[str]]:
    """(rows, grid field names) of an existing index.csv; none when it is missing or unreadable."""
    try:
        with open(path, newline="") as fh:
            reader = csv.DictReader(fh)
            rows = list(reader)
            names = reader.fieldnames or []
    except (OSError, csv.Error, UnicodeDecodeError):
        return [], []
    if "run_id" not in names:
        return [], []
    return rows, [k for k in names if k not in INDEX_FIXED]


def check_dask_address(address: str) -> str:
    """A scheduler address ``scheme://host:port`` (InputError naming --dask otherwise)."""
    from urllib.parse import urlsplit

    try:
        u = urlsplit(address)
        port = u.port
    except ValueError:
        port = None
        u = None
    if u is None or u.scheme not in DASK_SCHEMES or not u.hostname or (u.scheme != "inproc" and port is None):
        raise InputError(f"not a scheduler address {address!r} (expected e.g. tcp://host:8786)", field="--dask")
    return address


def dask_client(dask: str | None, dask_local: int | None):
    """(client, cluster or None); a scheduler that does not answer within DASK_CONNECT_TIMEOUT, or no
    ``dask`` installed, is an InputError naming the option."""
    import logging

    option = "--dask-local" if dask_local else "--dask"
    try:
        from dask import config
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise InputError("needs Dask, an optional dependency: pip install 'rexfs[dask]'", field=option) from None

    if dask_local:
        # the workers ignore Ctrl-C (the whole process group gets it: rexfs stops and closes them) and log
        # nothing below critical (a stop cancels running units, a busy worker misses a heartbeat at close;
        # a task that fails reaches rexfs as its exception)
        with config.set(LOCAL_WORKER_ENV), _signals_ignored():
            cluster = LocalCluster(n_workers=dask_local, threads_per_worker=1, processes=True, dashboard_address=":0",
                                   silence_logs=logging.CRITICAL)
        return Client(cluster), cluster
    check_dask_address(dask)
    try:
        return Client(dask, timeout=DASK_CONNECT_TIMEOUT), None
    except (OSError, TimeoutError) as e:
        raise InputError(f"cannot reach the Dask scheduler at {dask} within {DASK_CONNECT_TIMEOUT:g} s "
                         f"({type(e).__name__})", field="--dask") from None


@contextmanager
def _signals_ignored():
    """SIGINT and SIGTERM ignored while the block starts processes (they inherit it): Ctrl-C, which
    the whole process group receives, then stops only this process, which stops the cluster."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def dashboard_line(client) -> str:
    """Where to watch a Dask batch: the scheduler's dashboard address (``client.dashboard_link``)."""
    if "dashboard" in client.scheduler_info().get("services", {}):
        return f"Dask dashboard: {client.dashboard_link}"
    return f"Dask scheduler {client.scheduler.address} serves no dashboard"


def run_specs(specs: list[RunSpec], out, *, jobs: int = -1, dask: str | None = None, dask_local: int | None = None,
              timeout: float | None = None, retry_failed: bool = False, rerun: bool = False,
              quiet: bool = False) -> list[dict]:
    """Run every spec and return one index row per spec, in spec order. A run finished before into
    ``out`` (same id) is skipped, and said so on stderr, unless ``rerun``; one that failed is redone
    with ``retry_failed``. ``jobs``: worker processes (-1: every core; capped at the cores, said on
    stderr). After a stop request the runs not started get :func:`not_started` rows (module docstring)."""
    import joblib

    from ..io import check_output_folder
    from ..search.parallel import cap_workers, max_workers, processes, run_task, stop_file
    from ..stopping import stop_requested

    out = check_output_folder(out)
    if dask and not dask_local:
        check_dask_address(dask)
    ids = [s.run_id for s in specs]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise InputError(f"two runs resolve to the same config (id {dup})", source=specs[0].source, field="grid")
    grid_keys = list(dict.fromkeys(k for s in specs for k in s.fields))
    rows: dict[str, dict] = {}
    todo = []
    kept = {"finished": 0, "failed": 0}
    for s in specs:
        prev = None if rerun else _previous(s, out)
        failed = prev is not None and prev.pop("_failed", False)
        if prev is None or (retry_failed and failed):
            todo.append(s)
        else:
            rows[s.run_id] = prev
            kept["failed" if failed else "finished"] += 1
    if rows:  # never silent: a rerun that does nothing says why
        print(skipped_line(len(rows), len(specs), out, kept["failed"]), file=sys.stderr, flush=True)
    validate_specs(todo)  # before any run (and before anything is written)
    n_jobs = max_workers() if jobs in (-1, 0, None) else cap_workers(jobs, "jobs")
    n_jobs = max(1, min(n_jobs, len(todo)))
    client = cluster = None
    if todo and (dask or dask_local):  # a dead scheduler fails here, before anything is written or shown
        client, cluster = dask_client(dask, dask_local)
        if not quiet:
            print(dashboard_line(client), file=sys.stderr, flush=True)
    out.mkdir(parents=True, exist_ok=True)
    bar = ProgressBar(len(specs), n_jobs, quiet, failed=FAILED)
    bar.done = len(rows)
    bar.failed = sum(r["status"] in FAILED for r in rows.values())
    bar.update()

    def record(row):
        rows[row["run_id"]] = row
        bar.update(row)
        write_index(out, [rows[i] for i in ids if i in rows], grid_keys)

    def tasks(stop):
        for s in todo:
            if stop_requested() is not None:  # no new run after a stop request
                return
            yield joblib.delayed(run_task)(stop, execute, s, str(out), timeout)

    try:
        if todo and client is None and n_jobs == 1:
            for s in todo:
                if stop_requested() is not None:
                    break
                record(execute(s, str(out), timeout))
        elif todo:
            with stop_file(out) as stop:
                if client is not None:
                    try:
                        with joblib.parallel_config(backend="dask"):
                            for row in joblib.Parallel(n_jobs=-1, return_as="generator_unordered")(tasks(stop)):
                                record(row)
                    finally:
                        close_dask(client, cluster)
                else:
                    with processes(n_jobs, return_as="generator_unordered") as parallel:
                        for row in parallel(tasks(stop)):
                            record(row)
    except BaseException:  # aborted (a second signal): the killed workers' staged folders go too
        for s in todo:
            for staged in out.glob(f".{s.folder_name}.tmp-*"):
                shutil.rmtree(staged, ignore_errors=True)
        raise
    for s in todo:
        if s.run_id not in rows:
            rows[s.run_id] = not_started(s)
    write_index(out, [rows[i] for i in ids], grid_keys)
    return [rows[i] for i in ids]


def skipped_line(kept: int, total: int, out: Path, failed: int = 0) -> str:
    """The stderr line of a batch that skips runs already in ``out``."""
    what = f"{kept - failed} finished" + (f", {failed} failed" if failed else "")
    return (f"rexfs: skipped {kept} of {total} run(s) already in {out} with the same resolved config ({what}): "
            "their results are kept; --rerun runs them again" + (", --retry-failed the failed ones" if failed else ""))


def close_dask(client, cluster) -> None:
    """Close a Dask client and its local cluster quietly: units still running when a search or batch
    stopped make the scheduler log timeouts and cancelled tasks (tracebacks, not errors of the run)."""
    import logging

    for name in ("distributed", "asyncio", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    try:
        client.close()
    finally:
        if cluster is not None:
            cluster.close()


def run_sweep(sweep, out=None, **kwargs) -> list[dict]:
    """Expand a sweep file and run it (see :func:`run_specs` for the options)."""
    name, specs = expand_sweep(sweep)
    return run_specs(specs, Path(out) if out else Path("results") / name, **kwargs)
