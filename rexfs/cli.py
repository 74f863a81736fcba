"""Command line: ``rexfs run``, ``rexfs evaluate``, ``rexfs verify``.

Exit status: 0 when the run ends ``optimal`` or ``infeasible``; 2 on bad input (one line on stderr
naming the file and the field; nothing is written); 3 when a solver failure leaves the result
uncertified (``numerical_failure``; the result is still written). ``rexfs verify`` exits 1 when a
certificate fails.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from . import __version__
from .config import RunConfig, config_echo, load_config
from .errors import InputError
from .io import write_json_atomic
from .solvers.status import NUMERICAL_FAILURE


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
               top: int | None = None) -> dict:
    """Solve one config and write ``result.json`` (+ ``grasp.png``, ``certificate.json``) into ``out_dir``."""
    from .search import solve

    problem = cfg.problem
    t0 = time.perf_counter()
    top = top or cfg.top
    method = method or cfg.method
    if top > 1 and method not in ("auto", "fast"):
        raise InputError(f"top = {top} needs method fast or auto, not {method!r}", field="search.top")
    res = solve(problem, method, tol=cfg.tol, progress=cfg.progress and not quiet,
                criterion=cfg.criterion, top=top)
    doc = {"rexfs_version": __version__, "name": cfg.name, "job": cfg.job}
    doc.update(res.to_dict(problem.candidates))
    doc["problem"] = {"dim": problem.dim, "candidates": problem.candidates.n, "fingers": problem.fingers,
                      "contact_model": problem.contact.kind, "combinations": problem.combinations,
                      "wrench_set": problem.wrench_set.to_dict(), "candidates_digest": problem.candidates.digest()}
    doc["config"] = config_echo(cfg)
    out_dir.mkdir(parents=True, exist_ok=True)
    doc["files"] = {"result": "result.json"}
    if cfg.plot and res.evaluation is not None:
        err = write_plot(out_dir / "grasp.png", problem, res.contacts, res.evaluation.worst_forces, res.rho,
                         f"{cfg.name}: {problem.fingers} fingers, {res.method}")
        if err:
            doc["plot_error"] = err
        else:
            doc["files"]["plot"] = "grasp.png"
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
    cfgs = [load_config(p) for p in args.configs]  # validate everything before writing anything
    worst = 0
    for cfg in cfgs:
        out = Path(args.out) if args.out and len(cfgs) == 1 else (
            Path(args.out) / cfg.name if args.out else Path("results") / cfg.name)
        doc = run_search(cfg, out, method=args.method, quiet=args.quiet, top=args.top)
        if not args.quiet:
            rho = "-" if doc["rho"] is None else f"{doc['rho']:.6g}"
            print(f"{cfg.name}: {doc['status']} rho={rho} contacts={doc['contacts']} "
                  f"({doc['timings']['wall']:.2f} s) -> {out / 'result.json'}")
        if doc["status"] == NUMERICAL_FAILURE:
            worst = 3
    return worst


def cmd_evaluate(args) -> int:
    from dataclasses import replace

    from .candidates import Candidates
    from .search.common import evaluate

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
    if args.out:
        out = Path(args.out)
        write_json_atomic(out / "evaluation.json", doc)
        if cfg.plot and ev.rho is not None:
            write_plot(out / "grasp.png", problem, ev.contacts, ev.worst_forces, ev.rho, f"{cfg.name}: evaluate")
    print(json.dumps({k: doc[k] for k in ("status", "rho", "contacts", "worst_vertex")} |
                     ({"nearest_candidates": extra["nearest_candidates"]} if extra else {})))
    return 3 if ev.status == NUMERICAL_FAILURE else 0


def cmd_verify(args) -> int:
    from .verify import verify_dir

    worst = 0
    for d in args.dirs:
        rep = verify_dir(d)
        if rep.ok:
            print(f"{d}: certificate verified ({rep.checked})")
        else:
            worst = 1
            print(f"{d}: VERIFICATION FAILED", file=sys.stderr)
            for p in rep.problems:
                print(f"  - {p}", file=sys.stderr)
    return worst


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rexfs", description="Globally optimal grasps for a required external force set.")
    p.add_argument("--version", action="version", version=f"rexfs {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run TOML config(s) and write result.json + plots")
    r.add_argument("configs", nargs="+", help="config file(s)")
    r.add_argument("--out", help="output folder (default results/<name>/)")
    r.add_argument("--method", help="override [search] method (auto, paper, exhaustive, modified)")
    r.add_argument("--quiet", action="store_true", help="no progress or summary lines")
    r.add_argument("--top", type=int, help="the K best combinations, ranked and certified (method fast)")
    r.set_defaults(func=cmd_run)
    v = sub.add_parser("verify", help="re-check the certificate in result folder(s) with independent code")
    v.add_argument("dirs", nargs="+")
    v.set_defaults(func=cmd_verify)
    e = sub.add_parser("evaluate", help="evaluate one given grasp of a config")
    e.add_argument("config")
    e.add_argument("--contacts", help="comma-separated 0-based candidate indices, e.g. 3,17,40")
    e.add_argument("--points", help="explicit points 'x,y,z;x,y,z;...' (normal and mu of the nearest candidate)")
    e.add_argument("--out", help="folder for evaluation.json and grasp.png")
    e.set_defaults(func=cmd_evaluate)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if getattr(args, "top", None) is not None and args.top < 1:
            raise InputError(f"--top must be >= 1, got {args.top}", field="--top")
        if getattr(args, "method", None) is not None:
            from .search import method_names
            if args.method not in method_names():
                raise InputError(f"unknown method {args.method!r} ({', '.join(method_names())})", field="--method")
        return args.func(args)
    except InputError as e:
        print(f"rexfs: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
