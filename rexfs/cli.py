"""Command line: ``rexfs run``, ``sweep``, ``report``, ``evaluate``, ``verify``.

Exit status (:mod:`rexfs.exit_codes`): 0 when the run ends with an answer (``optimal``,
``infeasible``, ...); 2 on bad input (one line on stderr naming the file and the field; nothing is
written) -- output locations included, checked before any work; 3 when a solver failure leaves the
result uncertified (``numerical_failure``; the result is still written); 4 when a single run passed
``--timeout`` and 130 when SIGINT / SIGTERM stopped it (its anytime result is written; a second
signal aborts at once, writing nothing). ``rexfs verify`` exits 1 when a certificate fails. Batches
and sweeps exit 1 when some run failed (each failure is in index.csv and its folder's error.json).

Every file of a single run is written into a temporary sibling folder that replaces ``--out`` as a
whole at the end (:func:`rexfs.io.staged_folder`).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np

from . import __version__
from .config import RunConfig, config_echo, load_config
from . import exit_codes
from .errors import InputError
from .exit_codes import BAD_INPUT, INTERNAL
from .io import check_folder_name, check_output_folder, staged_folder, write_json_atomic, write_text_atomic
from .resolved import CANDIDATES, CONFIG, load_resolved, problem_digest, resolved_files
from .solvers.status import INTERRUPTED, NUMERICAL_FAILURE, TIMEOUT

STATUS_EXIT = {NUMERICAL_FAILURE: exit_codes.UNCERTIFIED, TIMEOUT: exit_codes.TIMEOUT,
               INTERRUPTED: exit_codes.INTERRUPTED}  # every other status of a finished run: OK


def status_exit_code(status: str) -> int:
    """The exit code of a single run that ended with ``status``."""
    return STATUS_EXIT.get(status, exit_codes.OK)


@contextmanager
def stop_on_signals():
    """SIGINT / SIGTERM ask the running search or job to stop and write its anytime result
    (:func:`rexfs.search.progress.request_stop`); a second signal aborts at once
    (``KeyboardInterrupt``: the staged output folder is discarded)."""
    from .search.progress import clear_stop, request_stop, stop_requested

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


def _geometry_for_plot(problem):
    g = problem.geometry
    outline = getattr(g, "outline_vertices", None) if g is not None else None
    mesh = None
    if g is not None and problem.dim == 3 and hasattr(g, "to_trimesh"):
        try:
            mesh = g.to_trimesh()
        except Exception:  # a plot must never lose a result
            mesh = None
    return outline, mesh


def write_plot(path: Path, problem, contacts, forces, rho, title) -> str | None:
    from .plotting import plot_grasp

    outline, mesh = _geometry_for_plot(problem)
    try:
        plot_grasp(path, problem.candidates, list(contacts), outline=outline, mesh=mesh, forces=forces,
                   title=title, rho=rho)
    except Exception as exc:  # report, do not fail the run
        return f"plot failed: {exc}"
    return None


def run_search(cfg: RunConfig, out_dir: Path, *, method: str | None = None, quiet: bool = False,
               top: int | None = None, deadline: float | None = None, extra: dict | None = None) -> dict:
    """Solve one config and write ``result.json`` (+ ``grasp.png``, ``certificate.json``) into ``out_dir``
    (a staged folder, see :func:`rexfs.io.staged_folder`). Past ``deadline`` or on a stop request the
    result is the search's anytime answer (status timeout / interrupted; no certificate, no polishing)."""
    from .search import solve

    problem = cfg.problem
    t0 = time.perf_counter()
    top = top or cfg.top
    method = method or cfg.method
    if top > 1 and method not in ("auto", "fast"):
        raise InputError(f"top = {top} needs method fast or auto, not {method!r}", field="search.top")
    cfg = replace(cfg, top=top, method=method)  # what runs is what config.toml records
    res = solve(problem, method, tol=cfg.tol, progress=cfg.progress and not quiet,
                criterion=cfg.criterion, top=top, deadline=deadline,
                jobs=cfg.jobs if method in ("auto", "fast") else 1)
    doc = {"rexfs_version": __version__, "name": cfg.name, "job": cfg.job, **(extra or {})}
    doc.update(res.to_dict(problem.candidates))
    out_dir.mkdir(parents=True, exist_ok=True)
    # the resolved problem, for rexfs verify and reruns; the digest is of the problem as re-read
    for fname, text in resolved_files(cfg).items():
        write_text_atomic(out_dir / fname, text)
    doc["problem"] = {"dim": problem.dim, "candidates": problem.candidates.n, "fingers": problem.fingers,
                      "contact_model": problem.contact.kind, "combinations": problem.combinations,
                      "wrench_set": problem.wrench_set.to_dict(), "candidates_digest": problem.candidates.digest(),
                      "digest": problem_digest(load_resolved(out_dir).problem)}
    doc["config"] = config_echo(cfg)
    doc["files"] = {"result": "result.json", "config": CONFIG, "candidates": CANDIDATES}
    if cfg.plot and res.evaluation is not None:
        err = write_plot(out_dir / "grasp.png", problem, res.contacts, res.evaluation.worst_forces, res.rho,
                         f"{cfg.name}: {problem.fingers} fingers, {res.method}")
        if err:
            doc["plot_error"] = err
        else:
            doc["files"]["plot"] = "grasp.png"
    if cfg.refine and res.evaluation is not None and res.status not in (TIMEOUT, INTERRUPTED):
        from dataclasses import replace as _replace

        from .candidates import Candidates
        from .polish import polish
        from .search.common import evaluate

        pr = polish(problem, res.contacts, **cfg.refine)
        doc["refined"] = pr.to_dict()
        if cfg.plot and pr.status == "improved":
            c = problem.candidates
            moved = Candidates(pr.points, c.normals[list(pr.contacts)], c.mu[list(pr.contacts)])
            both = Candidates(np.vstack([c.points, pr.points]), np.vstack([c.normals, moved.normals]),
                              np.concatenate([c.mu, moved.mu]))
            ev = evaluate(_replace(problem, candidates=moved, fingers=len(pr.contacts)), range(len(pr.contacts)),
                          total=False)
            err = write_plot(out_dir / "refined.png", _replace(problem, candidates=both),
                             range(c.n, c.n + len(pr.contacts)), ev.worst_forces, pr.rho,
                             f"{cfg.name}: polished on the faces")
            if not err:
                doc["files"]["refined_plot"] = "refined.png"
    if res.certificate is not None:
        write_json_atomic(out_dir / "certificate.json", res.certificate)
        doc["files"]["certificate"] = "certificate.json"
    doc["timings"]["wall"] = time.perf_counter() - t0
    write_json_atomic(out_dir / "result.json", doc)  # last: a result never points at missing files
    return doc


def _parse_contacts(text: str) -> list[int]:
    try:
        return [int(x) for x in text.replace(" ", "").split(",") if x]
    except ValueError:
        raise InputError(f"--contacts must be comma-separated integers, got {text!r}", field="--contacts") from None


def _parse_points(text: str, dim: int) -> np.ndarray:
    try:
        pts = np.array([[float(v) for v in p.split(",")] for p in text.split(";") if p.strip()])
    except ValueError:
        raise InputError(f"--points must be 'x,y[,z];x,y[,z];...', got {text!r}", field="--points") from None
    if pts.ndim != 2 or pts.shape[1] != dim or not np.isfinite(pts).all():
        raise InputError(f"--points needs {dim} finite coordinates per point", field="--points")
    return pts


def cmd_run(args) -> int:
    paths = [Path(p) for p in args.configs]
    batch = len(paths) > 1 or any(p.is_dir() for p in paths) or _runner_options(args)
    if not batch:
        return _run_one(args, paths[0])
    from .experiments import run_specs, specs_from_configs

    out = check_output_folder(Path(args.out) if args.out else Path("results") / "batch")
    specs = specs_from_configs(paths)
    specs = [_override(s, args) for s in specs]
    rows = run_specs(specs, out, **_runner_kwargs(args))
    return _summarize(rows, args.quiet)


def _run_one(args, path: Path) -> int:
    """One config, any job: validated, the output checked, then run with ``--timeout`` and the
    signal handlers, every file staged and moved into ``--out`` (default results/<name>/) at once."""
    deadline = None if args.timeout is None else time.monotonic() + args.timeout
    with stop_on_signals():  # a signal while loading stops the run at its first check
        return _run_one_job(args, path, deadline)


@contextmanager
def _notice_if_slow(message: str, quiet: bool, after: float = 1.0):
    """Print ``message`` on stderr if the block is still running ``after`` seconds in (reading a
    100,000-candidate file): a long start is never silent."""
    timer = threading.Timer(after, lambda: print(f"rexfs: {message} ...", file=sys.stderr, flush=True))
    timer.daemon = True
    if not quiet:
        timer.start()
    try:
        yield
    finally:
        timer.cancel()


def _run_one_job(args, path: Path, deadline: float | None) -> int:
    from .config import read_job
    from .search.progress import time_limit

    job, doc = read_job(path)
    if job in ("reach", "grasp"):
        from .robots.jobs import run_robot_job

        return run_robot_job(job, doc, path, args, deadline=deadline)
    if job == "closure":
        from .closure_job import parse_closure, run_closure

        parse_closure(doc, str(path))  # validated before anything is written
        name = check_folder_name(doc.get("name", path.stem), source=str(path))
        out = check_output_folder(Path(args.out) if args.out else Path("results") / name, replace=True)
        with time_limit(deadline), staged_folder(out) as tmp:
            res = run_closure(doc, str(path), tmp, str(doc.get("name", path.stem)))
        if not args.quiet:
            print(f"{res['name']}: {res['status']} ({res['sdp_calls']} SDP calls, {res['time']:.2f} s) "
                  f"-> {out / 'result.json'}")
        return status_exit_code(res["status"])
    with _notice_if_slow(f"reading {path} and building the problem", args.quiet):
        cfg = load_config(path)  # validated before anything is written
    name = check_folder_name(cfg.name, source=str(path))
    out = check_output_folder(Path(args.out) if args.out else Path("results") / name, replace=True)
    with staged_folder(out) as tmp:
        doc = run_search(cfg, tmp, method=args.method, quiet=args.quiet, top=args.top, deadline=deadline)
    if not args.quiet:
        rho = "-" if doc["rho"] is None else f"{doc['rho']:.6g}"
        more = ""
        if doc["status"] in (TIMEOUT, INTERRUPTED):
            lb, gap = doc.get("lower_bound"), doc.get("gap")
            more = f" lower_bound={lb:.6g}" + ("" if gap is None else f" gap={gap:.3g}")
        print(f"{cfg.name}: {doc['status']} rho={rho}{more} contacts={doc['contacts']} "
              f"({doc['timings']['wall']:.2f} s) -> {out / 'result.json'}")
    return status_exit_code(doc["status"])


def _runner_options(args) -> bool:
    return any(getattr(args, k, None) not in (None, False) for k in ("jobs", "dask", "dask_local",
                                                                       "retry_failed"))


def _runner_kwargs(args) -> dict:
    return {"jobs": args.jobs or -1, "dask": args.dask, "dask_local": args.dask_local, "timeout": args.timeout,
            "retry_failed": args.retry_failed, "quiet": args.quiet}


def _override(spec, args):
    from dataclasses import replace

    from .experiments import set_dotted

    if args.method is None and args.top is None:
        return spec
    doc = copy.deepcopy(spec.document)
    if args.method is not None:
        set_dotted(doc, "search.method", args.method, source=spec.source)
    if args.top is not None:
        set_dotted(doc, "search.top", args.top, source=spec.source)
    return replace(spec, document=doc)


def _summarize(rows, quiet) -> int:
    from .experiments import FAILED

    bad = [r for r in rows if r["status"] in FAILED]
    if not quiet:
        print(f"{len(rows)} runs: {len(rows) - len(bad)} finished, {len(bad)} failed")
        for r in bad:
            print(f"  {r['folder']}: {r['status']}: {r.get('message', '')}")
    return 1 if bad else 0


def cmd_sweep(args) -> int:
    from .config import is_config, is_sweep, read_toml
    from .experiments import expand_sweep, run_specs

    doc = read_toml(args.sweep)
    if is_config(doc) and not is_sweep(doc):
        raise InputError("this is a config, not a sweep file (no base/grid/cases): use rexfs run", source=args.sweep)
    if args.out:
        check_output_folder(args.out)
    name, specs = expand_sweep(args.sweep)
    specs = [_override(s, args) for s in specs]
    out = check_output_folder(Path(args.out) if args.out else Path("results") / name)
    rows = run_specs(specs, out, **_runner_kwargs(args))
    if not args.quiet:
        print(f"index: {out / 'index.csv'}")
    return _summarize(rows, args.quiet)


def cmd_report(args) -> int:
    from .report import write_report

    paths = write_report(Path(args.dir), out=Path(args.out) if args.out else None)
    for p in paths:
        print(p)
    return 0


def cmd_evaluate(args) -> int:
    from dataclasses import replace

    from .candidates import Candidates
    from .search.common import evaluate

    out = check_output_folder(args.out, replace=True) if args.out else None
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
        own = Candidates(pts, cands.normals[near], cands.mu[near], cands.labels[near], "--points")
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
    return status_exit_code(ev.status)


def cmd_verify(args) -> int:
    from .exit_codes import BAD_INPUT, FAILED, OK
    from .verify import verify_dir

    worst = OK
    for d in args.dirs:
        rep = verify_dir(d, tol=args.tol, config=args.config)
        if rep.ok:
            c = rep.checked
            print(f"{d}: certificate verified: {c.get('claimed')} claimed combination(s) exact, every other "
                  f"combination proved within tol {c.get('tol'):g} ({c.get('duals')} duals, {c.get('tuples')} "
                  f"tuples, {c.get('solver_rechecked', 0)} solver-decided re-solved)")
        elif rep.not_applicable:
            worst = max(worst, BAD_INPUT)
            print(f"rexfs: error: {d}: nothing to verify: {rep.not_applicable}", file=sys.stderr)
        else:
            worst = max(worst, FAILED) if worst != BAD_INPUT else worst
            print(f"{d}: VERIFICATION FAILED: {rep.problems[0]}", file=sys.stderr)
            for p in rep.problems[1:]:
                print(f"  - {p}", file=sys.stderr)
    return worst


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rexfs", description="Globally optimal grasps for a required external force set.")
    p.add_argument("--version", action="version", version=f"rexfs {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    def runner_options(q):
        q.add_argument("--method", help="override [search] method (auto, fast, paper, paper_sp2, exhaustive, modified)")
        q.add_argument("--top", type=int, help="the K best combinations, ranked and certified (method fast)")
        q.add_argument("--quiet", action="store_true", help="no progress or summary lines")
        q.add_argument("--jobs", type=int, help="parallel runs on this machine (default: all cores)")
        q.add_argument("--dask", metavar="ADDRESS", help="run on a dask.distributed scheduler, e.g. tcp://host:8786")
        q.add_argument("--dask-local", type=int, metavar="N", help="start a local Dask cluster of N worker processes")
        q.add_argument("--timeout", type=float, help="time limit per run, seconds: the run then writes its "
                       "anytime result (status timeout, incumbent, lower bound, gap) and exits 4")
        q.add_argument("--retry-failed", action="store_true", help="redo runs that failed before")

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
    v.add_argument("--tol", type=float, help="relative optimality tolerance to prove (default: the run's search.tol)")
    v.add_argument("--config", help="rebuild the problem from this config instead of DIR/config.toml")
    v.set_defaults(func=cmd_verify)
    e = sub.add_parser("evaluate", help="evaluate one given grasp of a config")
    e.add_argument("config")
    e.add_argument("--contacts", help="comma-separated 0-based candidate indices, e.g. 3,17,40")
    e.add_argument("--points", help="explicit points 'x,y,z;x,y,z;...' (normal and mu of the nearest candidate)")
    e.add_argument("--out", help="folder for evaluation.json and grasp.png")
    e.set_defaults(func=cmd_evaluate)
    return p


def main(argv=None) -> int:
    """The ``rexfs`` command; returns the exit status (:mod:`rexfs.exit_codes`), never raises: bad input
    is one line and ``BAD_INPUT``, an unexpected exception (a bug) one line and ``INTERNAL``."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:  # argparse: a usage error (2, usage printed) or --help / --version (0)
        return e.code if isinstance(e.code, int) else BAD_INPUT
    try:
        if getattr(args, "jobs", None) is not None and args.jobs < 1 and args.jobs != -1:
            raise InputError(f"--jobs must be >= 1, got {args.jobs}", field="--jobs")
        if getattr(args, "timeout", None) is not None and not args.timeout > 0:
            raise InputError(f"--timeout must be > 0, got {args.timeout}", field="--timeout")
        if getattr(args, "top", None) is not None and args.top < 1:
            raise InputError(f"--top must be >= 1, got {args.top}", field="--top")
        if getattr(args, "dask", None) is not None:
            from .experiments import check_dask_address
            check_dask_address(args.dask)
        if getattr(args, "method", None) is not None:
            from .search import method_names
            if args.method not in method_names():
                raise InputError(f"unknown method {args.method!r} ({', '.join(method_names())})", field="--method")
        return args.func(args)
    except InputError as e:
        print(f"rexfs: error: {e}", file=sys.stderr)
        return BAD_INPUT
    except KeyboardInterrupt:  # a second Ctrl-C, or one during a batch: stop now, no traceback
        print("rexfs: interrupted", file=sys.stderr)
        return exit_codes.INTERRUPTED
    except Exception as e:  # a bug: one line, a distinct exit; REXFS_TRACEBACK=1 re-raises for debugging
        if os.environ.get("REXFS_TRACEBACK"):
            raise
        msg = " ".join(str(e).split())[:300]
        print(f"rexfs: internal error: {type(e).__name__}: {msg} (a bug: please report it; REXFS_TRACEBACK=1 "
              "shows the traceback)", file=sys.stderr)
        return INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
