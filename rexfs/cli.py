"""Command line: ``rexfs run``, ``sweep``, ``report``, ``evaluate``, ``verify``, ``simulate``, ``export``,
``schema``, ``view``.

Exit status (:mod:`rexfs.exit_codes`): 0 when the run ends with an answer (``optimal``,
``infeasible``, ...); 2 on bad input (one line on stderr per problem, each naming the file and the
field: every problem of a config at once; nothing is written) -- output locations included, checked
before any work; 3 when a solver failure leaves the result uncertified (``numerical_failure``; the
result is still written); 4 when a single run passed ``--timeout`` and 130 when SIGINT / SIGTERM
stopped it (its anytime result is written; a second signal aborts at once, writing nothing) -- a
batch or sweep too (no further run starts; the runs in progress write their anytime result), and a
signal during start-up (one line). ``rexfs verify`` exits 1 when a certificate fails. Batches and
sweeps exit 1 when some run failed (each failure is in index.csv and its folder's error.json).
``rexfs schema JOB`` prints the JSON Schema of a job kind's config files. An unusable file or folder
met while writing (a read-only file system, a full disk) is one line naming it, exit 2.

Every file of a single run is written into a temporary sibling folder that replaces ``--out`` as a
whole at the end (:func:`rexfs.io.staged_folder`).
"""

from __future__ import annotations

if __name__ == "__main__":  # python -m rexfs.cli: a signal while the modules below load is one line too
    from rexfs._entry import guard

    guard()

import argparse
import copy
import json
import os
import signal
import math
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from ._version import __version__
from . import exit_codes
from .errors import InputError
from .exit_codes import BAD_INPUT, INTERNAL, OK
from .io import check_folder_name, check_output_folder, staged_folder, write_json_atomic
from .status import exit_code

@contextmanager
def stop_on_signals():
    """SIGINT / SIGTERM ask the running search or job to stop and write its anytime result
    (:func:`rexfs.stopping.request_stop`); a second signal aborts at once
    (``KeyboardInterrupt``: the staged output folder is discarded)."""
    from .stopping import clear_stop, request_stop, stop_requested

    def handler(signum, frame):
        if stop_requested() is not None:
            raise KeyboardInterrupt
        request_stop(signal.Signals(signum).name)

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        clear_stop()


def _parse_contacts(text: str) -> list[int]:
    try:
        contacts = [int(x) for x in text.replace(" ", "").split(",") if x]
    except ValueError:
        raise InputError(f"must be comma-separated integers, got {text!r}", field="--contacts") from None
    if not contacts:
        raise InputError(f"must name at least one candidate index, got {text!r}", field="--contacts")
    return contacts


def _parse_points(text: str, dim: int):
    import numpy as np

    try:
        pts = np.array([[float(v) for v in p.split(",")] for p in text.split(";") if p.strip()])
    except ValueError:
        raise InputError(f"--points must be 'x,y[,z];x,y[,z];...', got {text!r}", field="--points") from None
    if pts.ndim != 2 or pts.shape[1] != dim or not np.isfinite(pts).all():
        raise InputError(f"--points needs {dim} finite coordinates per point", field="--points")
    return pts


def cmd_run(args) -> int:
    paths = [Path(p) for p in args.configs]
    batch = len(paths) > 1 or any(p.is_dir() for p in paths) or args.jobs is not None or args.retry_failed
    if not batch:  # --dask / --dask-local split its search across the cluster
        return _run_one(args, paths[0])
    return _run_batch(args, paths)


def _run_batch(args, paths: list[Path]) -> int:
    from .experiments.runner import specs_from_configs

    out = check_output_folder(Path(args.out) if args.out else Path("results") / "batch")
    specs = specs_from_configs(paths)
    specs = [_override(s, args) for s in specs]
    return _run_specs(specs, out, args)


def _run_specs(specs, out: Path, args) -> int:
    """A batch or sweep, with the signal handlers: a signal starts no further run and lets the runs in
    progress write their anytime result (exit 130, :func:`_summarize`)."""
    from .experiments.runner import run_specs
    from .stopping import stop_requested

    with stop_on_signals():
        rows = run_specs(specs, out, **_runner_kwargs(args))
        stopped = stop_requested()
    return _summarize(rows, args.quiet, stopped)


def _run_one(args, path: Path) -> int:
    """One config, any job: validated, the output checked, then run with ``--timeout`` and the
    signal handlers, every file staged and moved into ``--out`` (default results/<name>/) at once."""
    deadline = None if args.timeout is None else time.monotonic() + args.timeout
    with stop_on_signals():  # a signal while loading stops the run at its first check
        return _run_one_job(args, path, deadline)


LARGE_INPUT = 10_000_000  # bytes: an input file this large is said at once (reading it takes a second or more)


@contextmanager
def _notice_if_slow(message: str, quiet: bool, after: float = 1.0):
    """Print ``message`` on stderr if the block is still running ``after`` seconds in (reading a
    100,000-candidate file): a long start is never silent. ``notice.now(why)`` prints it at once (a
    parse in C code can hold the interpreter lock past the timer)."""
    said = threading.Event()

    def say(why: str = "") -> None:
        if not quiet and not said.is_set():
            said.set()
            print(f"rexfs: {message}{why} ...", file=sys.stderr, flush=True)

    timer = threading.Timer(after, say)
    timer.daemon = True
    if not quiet:
        timer.start()
    try:
        yield say
    finally:
        timer.cancel()


def _large_inputs(doc: dict, base: Path) -> str:
    """The input files of a config document (:data:`rexfs.config.common.PATH_FIELDS`) of at least
    :data:`LARGE_INPUT` bytes, as text for the notice ("" when none)."""
    from .config.common import PATH_FIELDS

    found = []
    for section, key in PATH_FIELDS:
        table = doc.get(section)
        name = table.get(key) if isinstance(table, dict) else None
        try:
            size = (base / name).stat().st_size if isinstance(name, str) else 0
        except (OSError, ValueError):
            continue
        if size >= LARGE_INPUT:
            found.append(f"{section}.{key} {name}: {size / 1e6:.0f} MB")
    return f" ({', '.join(found)})" if found else ""


def _run_one_job(args, path: Path, deadline: float | None) -> int:
    """The file read and parsed once by its job kind (:data:`rexfs.jobs.JOBS`), validated before
    anything is written; then run into a staged folder."""
    from .config.common import read_toml
    from .config.sweep import refuse_sweep
    from .jobs import job_of

    source = str(path)
    doc = read_toml(path)
    refuse_sweep(doc, source)
    job = job_of(doc, source)
    try:
        with _notice_if_slow(f"reading {path} and building the problem", args.quiet) as notice:
            large = _large_inputs(doc, path.parent)
            if large:
                notice(large)
            spec = job.parse(doc, source, path.parent)
    except InputError as e:
        raise e.located(source) from None
    if (args.dask or args.dask_local) and job.options is None:  # no search to split: a batch of one on the cluster
        return _run_batch(args, [path])
    name = check_folder_name(spec.name, source=source)
    out = check_output_folder(Path(args.out) if args.out else Path("results") / name, replace=True)
    with _dask(args) as client, staged_folder(out) as tmp:
        if job.options is not None:
            spec = job.options(spec, method=args.method, top=args.top, dask=client)
        res = job.run(spec, tmp, progress=not args.quiet, deadline=deadline)
    if not args.quiet:
        print(f"{job.summary(res.to_dict())} -> {out / 'result.json'}")
    return exit_code(res.status)


@contextmanager
def _dask(args):
    """The Dask client of ``--dask`` / ``--dask-local`` (None without them), closed at the end."""
    if not (args.dask or args.dask_local):
        yield None
        return
    from .experiments.runner import close_dask, dashboard_line, dask_client

    client, cluster = dask_client(args.dask, args.dask_local)
    try:
        if not args.quiet:
            print(dashboard_line(client), file=sys.stderr, flush=True)
        yield client
    finally:
        close_dask(client, cluster)


def _runner_kwargs(args) -> dict:
    return {"jobs": args.jobs or -1, "dask": args.dask, "dask_local": args.dask_local, "timeout": args.timeout,
            "retry_failed": args.retry_failed, "rerun": args.rerun, "quiet": args.quiet}


def _override(spec, args):
    from dataclasses import replace

    from .experiments.runner import set_dotted

    if args.method is None and args.top is None:
        return spec
    doc = copy.deepcopy(spec.document)
    if args.method is not None:
        set_dotted(doc, "search.method", args.method, source=spec.source)
    if args.top is not None:
        set_dotted(doc, "search.top", args.top, source=spec.source)
    return replace(spec, document=doc)


def _summarize(rows, quiet, stopped: str | None = None) -> int:
    """The batch's summary line (and its failures); ``stopped``: the signal that stopped it (exit 130,
    one stderr line saying what was kept)."""
    from .experiments.runner import NOT_STARTED
    from .status import FAILED, INTERRUPTED

    bad = [r for r in rows if r["status"] in FAILED]
    cut = [r for r in rows if r["status"] == INTERRUPTED]
    waiting = sum(r.get("message") == NOT_STARTED for r in cut)
    if not quiet:
        print(f"{len(rows)} runs: {len(rows) - len(bad) - len(cut)} finished, {len(bad)} failed"
              + (f", {len(cut)} interrupted" if cut else ""))
        for r in bad:
            print(f"  {r['folder']}: {r['status']}: {r.get('message', '')}")
    if stopped is not None:
        print(f"rexfs: interrupted ({stopped}): {len(cut) - waiting} run(s) stopped with their anytime result, "
              f"{waiting} not started; the same command again runs them (finished runs are kept)", file=sys.stderr)
        return exit_codes.INTERRUPTED
    return 1 if bad else 0


def cmd_sweep(args) -> int:
    from .config.common import read_toml
    from .config.sweep import is_sweep
    from .experiments.runner import expand_sweep
    from .jobs import is_config

    doc = read_toml(args.sweep)
    if is_config(doc) and not is_sweep(doc):
        raise InputError("this is a config, not a sweep file (no base/grid/cases): use rexfs run", source=args.sweep)
    if args.out is not None:
        check_output_folder(args.out)
    name, specs = expand_sweep(args.sweep)
    specs = [_override(s, args) for s in specs]
    out = check_output_folder(Path(args.out) if args.out is not None else Path("results") / name)
    code = _run_specs(specs, out, args)
    if not args.quiet:
        print(f"index: {out / 'index.csv'}")
    return code


def cmd_report(args) -> int:
    from .experiments.report import write_report

    root = Path(args.dir)
    if root.is_dir():  # a missing DIR is write_report's one line
        out = check_output_folder(Path(args.out) if args.out is not None else root,
                                  field="--out" if args.out is not None else "DIR")
    else:
        out = None
    paths = write_report(root, out=out)
    for p in paths:
        print(p)
    return 0


def cmd_evaluate(args) -> int:
    from dataclasses import replace

    import numpy as np

    from .jobs.force_bound import load_config
    from .problem.candidates import Candidates
    from .jobs.search import write_plot
    from .search.common import evaluate

    out = check_output_folder(args.out, replace=True) if args.out is not None else None
    cfg = load_config(args.config)
    problem = cfg.problem
    extra = {}
    if (args.contacts is None) == (args.points is None):
        raise InputError("give exactly one of --contacts or --points", field="--contacts")
    if args.contacts is not None:
        contacts = _parse_contacts(args.contacts)
        n = problem.candidates.n
        bad = [c for c in contacts if not 0 <= c < n]
        if bad or len(set(contacts)) != len(contacts):
            raise InputError(f"contacts must be distinct indices in [0, {n}), got {contacts}", field="--contacts")
    else:
        pts = _parse_points(args.points, problem.dim)
        cands = problem.candidates
        dist = np.linalg.norm(cands.points[None, :, :] - pts[:, None, :], axis=2)
        near = dist.argmin(axis=1)
        own = Candidates(pts, cands.normals[near], cands.mu[near], cands.labels[near], "--points", orientation="outward")
        extra = {"points": pts.tolist(), "nearest_candidates": near.tolist(),
                 "distance_to_nearest": dist[np.arange(len(pts)), near].tolist()}
        problem = replace(problem, candidates=own, fingers=len(pts))
        contacts = list(range(len(pts)))
    if len(contacts) != problem.fingers:
        problem = replace(problem, fingers=len(contacts))
    ev = evaluate(problem, contacts)
    doc = {"rexfs_version": __version__, "name": cfg.name, "job": "evaluate"}
    doc.update(ev.to_dict(problem.candidates))
    doc["all_forces"] = np.nan_to_num(ev.forces, nan=0.0).tolist() if ev.forces is not None else None
    doc.update(extra)
    if out is not None:
        with staged_folder(out) as tmp:
            if cfg.plot and ev.rho is not None:
                write_plot(tmp / "grasp.png", problem, ev.contacts, ev.worst_forces, ev.rho, f"{cfg.name}: evaluate")
            write_json_atomic(tmp / "evaluation.json", doc)
    print(json.dumps({k: doc[k] for k in ("status", "rho", "contacts", "worst_vertex")} |
                     ({"nearest_candidates": extra["nearest_candidates"]} if extra else {})))
    return exit_code(ev.status)


def _job_of(folder) -> str | None:
    """The ``job`` a result folder's ``result.json`` names (None when it cannot be read: the verifier says why)."""
    from .io import read_json

    try:
        doc = read_json(Path(folder) / "result.json")
    except Exception:  # the verifier reports the file's problem
        return None
    return doc.get("job") if isinstance(doc, dict) else None


def cmd_verify(args) -> int:
    from .exit_codes import BAD_INPUT, FAILED, OK
    from .search.verify import check_tol, verify_dir

    tol = check_tol(args.tol, "--tol")
    worst = OK
    for d in args.dirs:
        grasp = _job_of(d) == "grasp"
        if grasp:
            from .robots.verify_grasp import verify_grasp_dir

            rep = verify_grasp_dir(d, config=args.config)
        else:
            rep = verify_dir(d, tol=tol, config=args.config)
        if rep.ok and grasp:
            others = ", the table and the other links" if rep.checked.get("self_collision") else " and the table"
            print(f"{d}: collision certificate verified: {rep.checked.get('planes')} separating planes, every "
                  f"fingertip on its contact, every link clear of the object's pieces{others}")
        elif rep.ok:
            c = rep.checked
            print(f"{d}: certificate verified: {c.get('claimed')} claimed combination(s) exact, every other "
                  f"combination proved within tol {c.get('tol'):g} ({c.get('duals')} duals, {c.get('tuples')} "
                  f"tuples, {c.get('solver_rechecked', 0)} solver-decided re-solved)")
        elif rep.not_applicable:
            worst = max(worst, BAD_INPUT)
            print(f"rexfs: error: {d}: nothing to verify: {rep.not_applicable}", file=sys.stderr)
        elif rep.bad_input:  # a file no reader may trust (a key twice, NaN, nested too deep, not JSON)
            worst = max(worst, BAD_INPUT)
            print(f"rexfs: error: {d}: {rep.bad_input}", file=sys.stderr)
        else:
            worst = max(worst, FAILED) if worst != BAD_INPUT else worst
            print(f"{d}: VERIFICATION FAILED: {rep.problems[0]}", file=sys.stderr)
            for p in rep.problems[1:]:
                print(f"  - {p}", file=sys.stderr)
    return worst


def cmd_simulate(args) -> int:
    """The physics check of each run folder: a search folder's grasp, or a robot grasp folder's plan with
    ``--fingers spheres`` (:func:`rexfs.physics.simulate_dir`: physics.json and physics.png written into
    it); a robot grasp folder otherwise, and ``--protocol fc | tabletop``, the whole hand
    (:func:`_simulate_benchmark`: benchmark.json). Exit 0 with an answer (held or slipped), 2 for a
    folder with nothing to simulate. A negative control that held is a warning line (the check could
    not fail there)."""
    from .physics import simulate_dir
    from .problem.run_folder import RunFolder

    for d in args.dirs:
        if Path(d).is_dir():  # the results go into it: a read-only one is refused first
            check_output_folder(d, field="DIR")
        if args.protocol != "wrench":
            _simulate_benchmark(args, d, d)
            continue
        folder = RunFolder(d)
        if args.fingers != "spheres" and folder.result.get("job") == "grasp":  # the robot's whole hand
            _simulate_benchmark(args, d, folder)
            continue
        run = simulate_dir(d, scales=not args.no_bisection, survival=not args.no_bisection, fingers=args.fingers)
        if run.result.controls_held:
            print(f"rexfs: warning: {d}: negative control(s) held: {', '.join(run.result.controls_held)}",
                  file=sys.stderr)
        if not args.quiet:
            s = run.result.summary()
            sv = s["survival"]
            more = "" if not sv else (f"; survives mu x {sv['smallest_mu_factor']}, load x "
                                      f"{sv['largest_load_factor']:.4g}")
            print(f"{d}: {run.status}: {run.message}{more} -> {Path(d) / 'physics.json'}")
    return OK


def _simulate_benchmark(args, d, folder) -> None:
    """``rexfs simulate --protocol wrench | fc | tabletop`` of the robot grasp folder ``d`` (``folder``:
    it, or its :class:`~rexfs.problem.run_folder.RunFolder` already read): the whole hand,
    position-controlled (:mod:`rexfs.physics.benchmark`), under the task's W_R, or the benchmark's
    force-closure or lifting test; ``benchmark.json`` written into it, its summary line printed."""
    from .physics.benchmark import Protocol, run_protocol

    fields = {"kp": args.kp, "accel": args.accel, "hold": args.hold, "mass": args.mass, "max_move": args.max_move,
              "max_turn": args.max_turn, "max_start_penetration": args.max_start_penetration}
    if args.friction is not None:
        fields["friction"] = tuple(args.friction)
    for name, value in fields.items():
        if name != "friction" and value is not None and not (math.isfinite(value) and value > 0):
            raise InputError(f"must be a positive number, got {value}", field=f"--{name.replace('_', '-')}")
    protocol = Protocol(**{k: v for k, v in fields.items() if v is not None})
    block = run_protocol(folder, args.protocol, protocol)
    if not args.quiet:
        n, held = len(block["directions"]), sum(o["held"] for o in block["directions"])
        held = (f"{held}/6 directions, " if args.protocol == "fc" else
                f"{held}/{n} W_R vertices held, " if args.protocol == "wrench" and n else "")
        print(f"{d}: {args.protocol} {'success' if block['success'] else 'failure'}: {block['message']} ({held}"
              f"start penetration {block['start_penetration'] * 1e3:.1f} mm) -> {Path(d) / 'benchmark.json'}")


def cmd_export(args) -> int:
    """A robot grasp folder in another tool's format (:mod:`rexfs.robots.export`)."""
    from .robots.export import export_dir

    if args.out is not None:
        check_output_folder(Path(args.out).parent, field="--out")
    path = export_dir(args.dir, args.format, args.out)
    if not args.quiet:
        print(f"{args.dir}: exported ({args.format}) -> {path}")
    return OK


def cmd_view(args) -> int:
    """Serve DIR's ``view.html`` on 127.0.0.1 (a free port), print its address and open it in the
    browser (not with ``--no-browser``); serve until Ctrl-C or ``--timeout`` seconds."""
    import webbrowser

    from .viz.scene import VIEW, serve

    folder = Path(args.dir)
    if (folder / VIEW).is_symlink():  # serve() sends no file through a link
        raise InputError(f"{VIEW} is a symbolic link: only the folder's own files are served", source=args.dir)
    if not (folder / VIEW).is_file():
        raise InputError(f"no {VIEW} in this folder (a run writes it when [output] plot = true)" if folder.is_dir()
                         else "not a result folder", source=args.dir)
    server = serve(folder)
    url = f"http://{server.server_address[0]}:{server.server_address[1]}/{VIEW}"
    print(f"serving {url} (Ctrl-C stops; the page also works offline from {(folder / VIEW).resolve().as_uri()})",
          flush=True)
    # without a display, webbrowser would start a text browser (lynx, w3m) in this terminal
    graphical = sys.platform in ("darwin", "win32") or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if not args.no_browser and not (graphical and webbrowser.open(url)):
        print("rexfs: no graphical browser found: open the address above", file=sys.stderr)
    try:
        threading.Event().wait(args.timeout)
    except KeyboardInterrupt:
        pass
    finally:
        server.shutdown()
        server.server_close()
    return 0


def schemas() -> dict:
    """The config models by job kind (:data:`rexfs.jobs.JOBS`), and ``sweep`` for sweep files."""
    from .config.sweep import SweepFile
    from .jobs import JOBS

    return {**{name: job.schema for name, job in JOBS.items()}, "sweep": SweepFile}


class _LazyChoices:
    """argparse choices asked of ``names()`` only when a value is checked or the help written: building
    the parser never imports the job kinds (a second of start-up before any notice could say so)."""

    def __init__(self, names):
        self.names = names

    def __contains__(self, value) -> bool:
        return value in self.names()

    def __iter__(self):
        return iter(tuple(self.names()))


def cmd_schema(args) -> int:
    from .config.common import json_schema

    print(json.dumps(json_schema(schemas()[args.job]), indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rexfs", description="Globally optimal grasps for a required external force set.")
    p.add_argument("--version", action="version", version=f"rexfs {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    def runner_options(q):
        q.add_argument("--method", help="override [search] method (auto, fast, paper, paper_sp2, exhaustive, modified)")
        q.add_argument("--top", type=int, help="the K best combinations, ranked and certified (method fast)")
        q.add_argument("--quiet", action="store_true", help="no progress or summary lines")
        q.add_argument("--jobs", type=int, help="parallel runs on this machine (default: all cores; more than the "
                       "cores is capped there, said on stderr)")
        q.add_argument("--dask", metavar="ADDRESS", help="run on a dask.distributed scheduler, e.g. tcp://host:8786 "
                       "(one config: its search split across the workers; several: the runs spread)")
        q.add_argument("--dask-local", type=int, metavar="N", help="the same on a local Dask cluster of N worker "
                       "processes (at most the cores: more is capped there, said on stderr)")
        q.add_argument("--timeout", type=float, help="time limit per run, seconds: the run then writes its "
                       "anytime result (status timeout, incumbent, lower bound, gap) and exits 4")
        q.add_argument("--retry-failed", action="store_true", help="redo runs that failed before")
        q.add_argument("--rerun", action="store_true", help="run again every run of a batch or sweep finished "
                       "before into --out (by default they are skipped, said on stderr)")

    r = sub.add_parser("run", help="run TOML config(s) or folders of them; write result.json + plots")
    r.add_argument("configs", nargs="+", help="config file(s) or folder(s)")
    r.add_argument("--out", help="output folder (default results/<name>/; batches: one folder per config)")
    runner_options(r)
    r.set_defaults(func=cmd_run)
    w = sub.add_parser("sweep", help="run a parameter sweep (base config x grid); writes index.csv")
    w.add_argument("sweep")
    w.add_argument("--out", help="output folder (default results/<sweep name>/)")
    runner_options(w)
    w.set_defaults(func=cmd_sweep)
    rp = sub.add_parser("report", help="tables (CSV, Markdown) and paper-style plots of every run below DIR")
    rp.add_argument("dir")
    rp.add_argument("--out", help="where to write (default: DIR)")
    rp.set_defaults(func=cmd_report)
    v = sub.add_parser("verify", help="re-check the certificate in result folder(s) with independent code")
    v.add_argument("dirs", nargs="+")
    v.add_argument("--tol", type=float, help="relative optimality tolerance to prove, in [1e-7, 1e-2] (default: the "
                   "run's search.tol)")
    v.add_argument("--config", help="rebuild the problem from this config instead of DIR/config.toml")
    v.set_defaults(func=cmd_verify)
    e = sub.add_parser("evaluate", help="evaluate one given grasp of a config")
    e.add_argument("config")
    e.add_argument("--contacts", help="comma-separated 0-based candidate indices, e.g. 3,17,40")
    e.add_argument("--points", help="explicit points 'x,y,z;x,y,z;...' (normal and mu of the nearest candidate)")
    e.add_argument("--out", help="folder for evaluation.json and grasp.png")
    e.set_defaults(func=cmd_evaluate)
    sm = sub.add_parser("simulate", help="simulate a run's grasp in MuJoCo at every W_R vertex (extra physics): a "
                        "search run's fingers as spheres (physics.json, physics.png), a robot grasp's whole hand "
                        "(benchmark.json)")
    sm.add_argument("dirs", nargs="+")
    sm.add_argument("--no-bisection", action="store_true",
                    help="skip the largest-scale and survival bisections (the nominal runs and controls only)")
    sm.add_argument("--fingers", choices=("hand", "spheres"),
                    help="a robot (grasp) result under --protocol wrench: hand (default), the whole hand "
                         "position-controlled to its squeeze posture (benchmark.json); spheres, the plan's own "
                         "check: spheres at the found fingertips pressing with the planned forces, with the slip "
                         "and survival checks (physics.json)")
    sm.add_argument("--protocol", choices=("wrench", "fc", "tabletop"), default="wrench",
                    help="wrench (default): every W_R vertex applied in turn (a search run, or a robot grasp with "
                         "--fingers spheres: the slip and survival checks; a robot grasp: its whole hand, "
                         "position-controlled); fc: the dexterous-grasp benchmark's force-closure test of a robot "
                         "grasp folder (the whole hand, position-controlled, pushed along +-x, +-y, +-z); tabletop: "
                         "its lift of the object 10 cm off the config's table (the whole hand writes "
                         "benchmark.json)")
    from .physics.benchmark import Protocol

    fc = Protocol()
    sm.add_argument("--kp", type=float,
                    help=f"fc/wrench: each hand joint's position gain (N m/rad; default {fc.kp:g})")
    sm.add_argument("--accel", type=float, help=f"fc: the push, as an acceleration of the object (m/s^2; default "
                                                f"{fc.accel:g}; wrench pushes with the W_R vertices themselves)")
    sm.add_argument("--hold", type=float, help=f"fc/wrench: each push's duration (s; default {fc.hold:g})")
    sm.add_argument("--mass", type=float, help=f"fc/wrench: the object's mass (kg; default {fc.mass:g})")
    sm.add_argument("--friction", type=float, nargs=2, metavar=("MU", "TORSIONAL"),
                    help=f"fc/wrench: friction, tangential and torsional (default {fc.friction[0]:g} "
                         f"{fc.friction[1]:g})")
    sm.add_argument("--max-move", type=float,
                    help=f"fc/wrench: the most the object may move (m; default {fc.max_move:g})")
    sm.add_argument("--max-turn", type=float, help=f"fc/wrench: the most it may turn (deg; default {fc.max_turn:g})")
    sm.add_argument("--max-start-penetration", type=float,
                    help=f"fc/wrench: the deepest the hand may start inside the object (m; default "
                         f"{fc.max_start_penetration:g})")
    sm.add_argument("--quiet", action="store_true", help="no summary line")
    sm.set_defaults(func=cmd_simulate)
    ex = sub.add_parser("export", help="a robot grasp folder for other tools: a neutral JSON record, or the "
                        "dexgraspbench per-grasp dictionary (Menagerie Allegro qpos)")
    ex.add_argument("dir")
    ex.add_argument("--format", choices=("json", "dexgraspbench"), default="json", help="json (default: grasp.export.json) or "
                    "dexgraspbench (grasp.dexgraspbench.npy, numpy.save of a dict)")
    ex.add_argument("--out", help="the file to write (default: into the folder)")
    ex.add_argument("--quiet", action="store_true", help="no summary line")
    ex.set_defaults(func=cmd_export)
    vw = sub.add_parser("view", help="open a result folder's interactive 3D view (view.html, served on 127.0.0.1)")
    vw.add_argument("dir")
    vw.add_argument("--no-browser", action="store_true", help="only print the address and serve")
    vw.add_argument("--timeout", type=float, help="stop serving after this many seconds (default: at Ctrl-C)")
    vw.set_defaults(func=cmd_view)
    s = sub.add_parser("schema", help="print the JSON Schema of a job kind's config files (or of sweep files), "
                       "for editors to complete and check them")
    s.add_argument("job", choices=_LazyChoices(schemas), metavar="JOB",  # a metavar: the parser never lists them
                   help="a job kind (rexfs.jobs.JOBS: search, closure, reach, grasp, ...) or sweep")
    s.set_defaults(func=cmd_schema)
    return p


PATH_ARGUMENTS = {"out": "--out", "configs": "CONFIG", "sweep": "SWEEP", "dir": "DIR", "dirs": "DIR",
                  "config": "CONFIG"}  # dest -> how an error names it (verify's --config: --config)


def _check_arguments(args) -> None:
    """The options checked before any command runs (InputError naming the option)."""
    for dest, label in PATH_ARGUMENTS.items():  # Path("") is the current folder: never what was meant
        value = getattr(args, dest, None)
        for v in value if isinstance(value, list) else [value]:
            if v is not None and not str(v).strip():
                label = "--config" if (dest, args.command) == ("config", "verify") else label
                raise InputError("is empty: give a path (an empty one would mean the current folder)", field=label)
    if getattr(args, "jobs", None) is not None and args.jobs < 1 and args.jobs != -1:
        raise InputError(f"--jobs must be >= 1, got {args.jobs}", field="--jobs")
    if getattr(args, "timeout", None) is not None and not args.timeout > 0:
        raise InputError(f"--timeout must be > 0, got {args.timeout}", field="--timeout")
    if getattr(args, "top", None) is not None and args.top < 1:
        raise InputError(f"--top must be >= 1, got {args.top}", field="--top")
    if getattr(args, "dask_local", None) is not None and args.dask_local < 1:
        raise InputError(f"--dask-local must be >= 1, got {args.dask_local}", field="--dask-local")
    if getattr(args, "dask", None) is not None:
        from .experiments.runner import check_dask_address
        check_dask_address(args.dask)
    if getattr(args, "method", None) is not None:
        from .search import method_names
        if args.method not in method_names():
            raise InputError(f"unknown method {args.method!r} ({', '.join(method_names())})", field="--method")
    if getattr(args, "jobs", None) is not None and args.jobs > 1 or getattr(args, "dask_local", None):
        from .search.parallel import cap_workers  # never more processes than cores (one stderr line)
        if args.jobs is not None and args.jobs > 1:
            args.jobs = cap_workers(args.jobs, "--jobs")
        if args.dask_local:
            args.dask_local = cap_workers(args.dask_local, "--dask-local")


@contextmanager
def _terminate_as_interrupt():
    """SIGTERM raises KeyboardInterrupt, as SIGINT does, until a command installs its own handlers
    (:func:`stop_on_signals`): a signal during start-up is one line and exit 130, never a traceback."""
    def handler(signum, frame):
        raise KeyboardInterrupt

    main_thread = threading.current_thread() is threading.main_thread()
    old = signal.getsignal(signal.SIGTERM) if main_thread else None
    if main_thread and old == signal.SIG_DFL:
        signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        if main_thread and old == signal.SIG_DFL:
            signal.signal(signal.SIGTERM, old)


def main(argv=None) -> int:
    """The ``rexfs`` command; returns the exit status (:mod:`rexfs.exit_codes`), never raises: bad input
    is one line and ``BAD_INPUT``, an unexpected exception (a bug) one line and ``INTERNAL``, a signal
    (SIGINT, SIGTERM) during start-up or after a first one one line and ``INTERRUPTED``."""
    from ._entry import restore

    restore()  # the start-up guard of rexfs._entry, where one was installed, hands over to the handling below
    try:
        with _terminate_as_interrupt():
            return _main(argv)
    except KeyboardInterrupt:  # in the few statements around _main's own handler
        return _interrupted()


def _interrupted() -> int:
    """One line, exit 130. A KeyboardInterrupt raised inside an ``eval`` (numpy's f2py evals lambdas
    while it imports) leaves CPython's "unhandled interrupt" flag set even once caught, and the
    interpreter would then end itself by SIGINT (exit -2); a trivial eval clears the flag."""
    eval("None")
    print("rexfs: interrupted", file=sys.stderr)
    return exit_codes.INTERRUPTED


def _main(argv) -> int:
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as e:  # argparse: a usage error (2, usage printed) or --help / --version (0)
            return e.code if isinstance(e.code, int) else BAD_INPUT
        _check_arguments(args)
        return args.func(args)
    except InputError as e:  # one line per problem
        print("\n".join(f"rexfs: error: {p}" for p in e.problems), file=sys.stderr)
        return BAD_INPUT
    except KeyboardInterrupt:  # start-up, a second Ctrl-C: stop now, no traceback
        return _interrupted()
    except BrokenPipeError:  # the reader went away (``rexfs schema search | head``): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return exit_codes.OK
    except OSError as e:  # a file system that refuses a write (read-only, full): the file, one line
        if e.filename is None or os.environ.get("REXFS_TRACEBACK"):
            return _internal(e)
        print(f"rexfs: error: {e.filename}: {e.strerror or e}", file=sys.stderr)
        return BAD_INPUT
    except Exception as e:  # a bug: one line, a distinct exit; REXFS_TRACEBACK=1 re-raises for debugging
        return _internal(e)


def _internal(e: Exception) -> int:
    if os.environ.get("REXFS_TRACEBACK"):
        raise e
    msg = " ".join(str(e).split())[:300]
    print(f"rexfs: internal error: {type(e).__name__}: {msg} (a bug: please report it; REXFS_TRACEBACK=1 "
          "shows the traceback)", file=sys.stderr)
    return INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
