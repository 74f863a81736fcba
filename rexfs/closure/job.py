"""``job = "closure"``: force-closure synthesis from a TOML config (Dai-Majumdar-Tedrake section 3.1;
the config: :mod:`rexfs.config.closure`).

Writes ``result.json`` (status, contact points, outward normals, mu, forces, SDP calls, time and
the independent check) and ``closure.png``. Past the run's deadline (or on SIGINT / SIGTERM) the
attempt in progress is dropped: status ``timeout`` / ``interrupted`` with the attempts finished.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .._version import __version__
from .synthesis import Cylinder, Ellipsoid, Sphere, closure_to_result_dict, synthesize_closure
from ..config.closure import parse_closure
from ..io import write_json_atomic

def _mesh(obj):
    import trimesh

    if isinstance(obj, Sphere):
        return trimesh.creation.icosphere(subdivisions=3, radius=obj.radius)
    if isinstance(obj, Cylinder):
        return trimesh.creation.cylinder(radius=obj.radius, height=obj.height, sections=48)
    if isinstance(obj, Ellipsoid):
        m = trimesh.creation.icosphere(subdivisions=3)
        m.apply_scale(1.0)
        m.vertices = m.vertices * np.asarray(obj.axes)
        return m
    return trimesh.convex.convex_hull(obj.vertices)


def run_closure(doc: dict, source: str, out_dir: Path, name: str, extra: dict | None = None,
                deadline: float | None = None) -> dict:
    """Parse ``doc`` (:func:`parse_closure`) and run it (:func:`run_parsed`)."""
    obj, opts, plot = parse_closure(doc, source)
    return run_parsed(obj, opts, plot, doc, source, out_dir, name, extra=extra, deadline=deadline)


def run_parsed(obj, opts: dict, plot: bool, doc: dict, source: str, out_dir: Path, name: str,
               extra: dict | None = None, deadline: float | None = None) -> dict:
    """Synthesize (``obj``, ``opts``, ``plot``: what :func:`parse_closure` returned for ``doc``), write
    result.json and closure.png; returns the result document. ``deadline`` (``time.monotonic()``, or
    the enclosing ``time_limit`` scope's) stops it between SDP calls."""
    from ..problem.candidates import Candidates
    from ..viz.plots import plot_grasp
    from ..search.progress import SearchStopped, time_limit

    t0 = time.perf_counter()
    opts = dict(opts)
    restarts = opts.pop("restarts")
    attempts, res, stopped = [], None, None
    with time_limit(deadline):
        for k in range(restarts):
            # randomized first; then once without randomization (it converges where random draws stall,
            # e.g. many contacts on a polyhedron, but never moves off a symmetric relaxation such as the
            # sphere's centre); then randomized with new seeds
            rnd = k != 1
            try:
                res = synthesize_closure(obj, **{**opts, "seed": opts["seed"] + k, "randomize": rnd})
            except SearchStopped as e:
                stopped = e
                break
            attempts.append({"seed": opts["seed"] + k, "randomized": rnd, "status": res.status,
                             "sdp_calls": res.sdp_calls, "message": res.message})
            if res.status in ("feasible", "infeasible"):
                break
    if res is None:  # stopped in the first attempt
        found = {"status": stopped.status, "contact_points": None, "contact_normals": None, "mu": opts["mu"],
                 "forces": None, "sdp_calls": 0, "inexact_sdp_calls": 0, "time": time.perf_counter() - t0,
                 "check": {}, "message": str(stopped), "cone": opts["cone"], "cone_edges": None}
    else:
        found = closure_to_result_dict(res)
        if stopped is not None:  # the finished attempts stay; their last answer was not certified
            found.update(status=stopped.status, message=f"{stopped}; last finished attempt: {res.message}",
                         sdp_calls=sum(a["sdp_calls"] for a in attempts))
    out = {"rexfs_version": __version__, "name": name, "job": "closure", **(extra or {}),
           "shape": type(obj).__name__.lower(), "n_contacts": opts["m"], **found, "attempts": attempts,
           "config": {"path": source, "document": doc}, "timings": {"wall": time.perf_counter() - t0}}
    res = res if stopped is None else None  # no plot of an unfinished synthesis
    out_dir.mkdir(parents=True, exist_ok=True)
    if plot and res is not None and res.contact_points is not None and res.contact_normals is not None:
        try:
            pts = np.asarray(res.contact_points, float)
            cands = Candidates(pts, np.asarray(res.contact_normals, float), opts["mu"])
            plot_grasp(out_dir / "closure.png", cands, list(range(len(pts))), mesh=_mesh(obj),
                       forces=np.asarray(res.forces, float), title=f"{name}: {res.status}")
            out["files"] = {"plot": "closure.png"}
        except Exception as exc:  # a plot never loses a result
            out["plot_error"] = str(exc)
    write_json_atomic(out_dir / "result.json", out)
    return out
