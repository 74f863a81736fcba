"""``job = "closure"``: force-closure synthesis from a TOML config (Dai-Majumdar-Tedrake section 3.1).

    job = "closure"
    name = "sphere3"
    [closure]
    shape = "sphere"          # sphere | ellipsoid | cylinder | polyhedron
    radius = 1.0              # sphere, cylinder
    height = 2.0              # cylinder (side surface, |z| <= height / 2)
    semi_axes = [1.0, 0.8, 0.6]   # ellipsoid
    vertices = [[...], ...]   # polyhedron (convex hull); shrink = 0.2 keeps contacts off edges
    contacts = 3              # 1 ... 64
    mu = 0.5                  # > 0 (force closure needs friction)
    cone = "nonlinear"        # nonlinear (eq. 10-11) | linearized (eq. 12-14, cone_edges edges)
    cone_edges = 8            # 3 ... 1024
    seed = 0
    max_iter = 50
    force_balance_cuts = false
    restarts = 3              # attempts: randomized, then once deterministic, then randomized seeds

Writes ``result.json`` (status, contact points, outward normals, mu, forces, SDP calls, time and
the independent check) and ``closure.png``. Past the run's deadline (or on SIGINT / SIGTERM) the
attempt in progress is dropped: status ``timeout`` / ``interrupted`` with the attempts finished.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .._version import __version__
from .shapes import CylinderSurface, EllipsoidSurface, PolyhedronSurface, SphereSurface
from .synthesis import closure_to_result_dict, synthesize_closure
from ..io import write_json_atomic

KEYS = {"shape", "radius", "height", "semi_axes", "vertices", "shrink", "contacts", "mu", "cone", "cone_edges",
        "seed", "max_iter", "force_balance_cuts", "restarts"}
MAX_CONTACTS = 64
SHAPE_KEYS = {"sphere": {"radius"}, "cylinder": {"radius", "height"}, "ellipsoid": {"semi_axes"},
              "polyhedron": {"vertices", "shrink"}}


def parse_closure(doc: dict, source: str):
    """(shape, options) from a config document; InputError names the file and the field."""
    from ..config.search import _Reader
    from ..validate import check_cone_edges, check_document_numbers

    check_document_numbers(doc, source)
    top = _Reader(doc, "", source)
    top.allow({"name", "job", "closure", "output"})
    r = _Reader(top.table("closure"), "closure", source)
    r.allow(KEYS)
    shape = r.string("shape", None, tuple(SHAPE_KEYS))
    for k in r.t:
        if k in {"radius", "height", "semi_axes", "vertices", "shrink"} and k not in SHAPE_KEYS[shape]:
            raise r.err(k, f"not used by shape {shape!r}")
    if shape == "sphere":
        obj = SphereSurface(r.number("radius", 1.0, positive=True))
    elif shape == "cylinder":
        obj = CylinderSurface(r.number("radius", 1.0, positive=True), r.number("height", 2.0, positive=True))
    elif shape == "ellipsoid":
        axes = r.array("semi_axes", ndim=1, width=3, default=np.array([1.0, 0.8, 0.6]))
        if (axes <= 0).any():
            raise r.err("semi_axes", "must be positive")
        obj = EllipsoidSurface(tuple(float(a) for a in axes))
    else:
        V = r.array("vertices", ndim=2, width=3)
        shrink = r.number("shrink", 0.2, positive=True)
        if shrink >= 1:
            raise r.err("shrink", "must be < 1")
        try:
            obj = PolyhedronSurface(V, shrink)
        except Exception as e:  # qhull: degenerate vertex sets
            raise r.err("vertices", f"not a 3D convex polyhedron: {e}") from None
    opts = {"m": r.number("contacts", 3, integer=True, positive=True), "mu": r.number("mu", 0.5, positive=True),
            "cone": r.string("cone", "nonlinear", ("nonlinear", "linearized")),
            "n_edges": r.number("cone_edges", 8, integer=True, positive=True),
            "seed": r.number("seed", 0, integer=True, nonneg=True),
            "max_iter": r.number("max_iter", 50, integer=True, nonneg=True),
            "force_balance_cuts": r.boolean("force_balance_cuts", False)}
    check_cone_edges(opts["n_edges"], source=source, field="closure.cone_edges")
    if opts["m"] > MAX_CONTACTS:
        raise r.err("contacts", f"must be <= {MAX_CONTACTS} (the BMI lifts every pair of contact variables: its "
                                f"size grows as contacts^2), got {opts['m']}")
    opts["restarts"] = r.number("restarts", 3, integer=True, positive=True)
    plot = _Reader(top.table("output"), "output", source)
    plot.allow({"plot"})
    return obj, opts, plot.boolean("plot", True)


def _mesh(obj):
    import trimesh

    if isinstance(obj, SphereSurface):
        return trimesh.creation.icosphere(subdivisions=3, radius=obj.radius)
    if isinstance(obj, CylinderSurface):
        return trimesh.creation.cylinder(radius=obj.radius, height=obj.height, sections=48)
    if isinstance(obj, EllipsoidSurface):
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
