"""``job = "closure"``: force-closure synthesis from a TOML config (Dai-Majumdar-Tedrake section 3.1;
the config: :mod:`rexfs.config.closure`).

Writes ``result.json`` (status, contact points, outward normals, mu, forces, SDP calls, time and
the independent check), ``closure.png`` and the interactive view (``scene.glb``, ``view.html``).
Past the run's deadline (or on SIGINT / SIGTERM) the attempt in progress is dropped: status
``timeout`` / ``interrupted`` with the attempts finished.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..config.closure import parse_closure
from ..result import JobRecord, draw, write_result
from ..status import FEASIBLE, INFEASIBLE
from .shapes import CylinderSurface, EllipsoidSurface, SphereSurface
from .synthesis import ClosureResult, synthesize_closure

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


@dataclass(repr=False)
class ClosureRun(JobRecord):
    """The result of a closure job (:mod:`rexfs.result`): the synthesis of its last finished attempt
    (stopped: that synthesis with the stop's status, or an empty one when stopped in the first
    attempt), every attempt, and the config it ran."""

    name: str
    shape: str
    n_contacts: int
    synthesis: ClosureResult
    attempts: list
    config: dict
    timings: dict

    job = "closure"

    @property
    def status(self) -> str:
        return self.synthesis.status

    @property
    def message(self) -> str:
        return self.synthesis.message

    @property
    def counters(self) -> dict:
        return {"sdp_calls": int(self.synthesis.sdp_calls), "attempts": len(self.attempts)}

    def facts(self) -> dict:
        return {"shape": repr(self.shape), "n_contacts": self.n_contacts}

    def to_dict(self) -> dict:
        return self.document({"shape": self.shape, "n_contacts": self.n_contacts, **self.synthesis.to_dict(),
                              "attempts": self.attempts, "config": self.config})


def run_closure(doc: dict, source: str, out_dir: Path, name: str, extra: dict | None = None,
                deadline: float | None = None) -> ClosureRun:
    """Parse ``doc`` (:func:`parse_closure`) and run it (:func:`run_parsed`)."""
    obj, opts, plot = parse_closure(doc, source)
    return run_parsed(obj, opts, plot, doc, source, out_dir, name, extra=extra, deadline=deadline)


def run_parsed(obj, opts: dict, plot: bool, doc: dict, source: str, out_dir: Path, name: str,
               extra: dict | None = None, deadline: float | None = None) -> ClosureRun:
    """Synthesize (``obj``, ``opts``, ``plot``: what :func:`parse_closure` returned for ``doc``), write
    result.json and closure.png; returns the result. ``deadline`` (``time.monotonic()``, or the
    enclosing ``time_limit`` scope's) stops it between SDP calls."""
    from ..stopping import Stopped, time_limit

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
            except Stopped as e:
                stopped = e
                break
            attempts.append({"seed": opts["seed"] + k, "randomized": rnd, "status": res.status,
                             "sdp_calls": res.sdp_calls, "message": res.message})
            if res.status in (FEASIBLE, INFEASIBLE):
                break
    if res is None:  # stopped in the first attempt
        found = ClosureResult(stopped.status, None, None, None, opts["mu"], 0, time.perf_counter() - t0, {},
                              str(stopped), cone=opts["cone"])
    elif stopped is not None:  # the finished attempts stay; their last answer was not certified
        found = replace(res, status=stopped.status, message=f"{stopped}; last finished attempt: {res.message}",
                        sdp_calls=sum(a["sdp_calls"] for a in attempts))
    else:
        found = res
    result = ClosureRun(name, type(obj).__name__.lower(), opts["m"], found, attempts,
                        {"path": source, "document": doc}, {"wall": time.perf_counter() - t0}, run=extra)
    if plot and stopped is None and res.contact_points is not None and res.contact_normals is not None:
        pts = np.asarray(res.contact_points, float)

        def draw_closure(path):
            from ..viz.plots import SI, plot_contacts

            plot_contacts(path, pts, res.contact_normals, opts["mu"], forces=np.asarray(res.forces, float),
                          forces_label="contact forces, zero net wrench", mesh=_mesh(obj),
                          title=f"{name}: {res.status}, mu = {opts['mu']:g}", units=SI)

        result.files, result.plot_error = draw(out_dir / "closure.png", draw_closure)
        from ..viz.scene import add_view, closure_scene

        add_view(result, out_dir, lambda doc: closure_scene(doc, _mesh(obj)))
    return write_result(result, out_dir)
