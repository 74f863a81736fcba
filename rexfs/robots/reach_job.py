"""``job = "reach"``: palm-centre reachability of a robot (sec. 3.2 / 4.2 of Dai-Majumdar-Tedrake).

    job = "reach"
    name = "irb140_map"
    [robot]
    urdf = "arm.urdf"          # relative to this file; default: the built-in IRB140 + hand
    palm_link = "palm"         # the link whose frame origin is the palm centre
    [reach]
    target = [0.5, 0.0, 0.4]   # one target (m, URDF base frame), or
    targets = [[...], ...]     # a list, or
    box_lower = [0.2, -0.3, 0.1]   # uniform samples in a box
    box_upper = [0.8, 0.3, 0.7]
    samples = 10000            # (at most 1,000,000 per run) or grid = [nx, ny, nz]: a regular grid over the box
    sample_seed = 0
    part = 0                   # this run answers samples part, part + parts, ... (sweeps split maps)
    parts = 1
    max_iter = 15              # sequential-SDP iterations per attempt
    restarts = 4               # attempts (new randomization seeds) after an `unknown`
    nonlinear_starts = 0       # > 0: also run scipy least-squares IK from this many random starts

Writes ``result.json``: ``answers`` (each: ``target``, ``outcome``, ``joint_angles`` by URDF joint
name, ``urdf``, ``palm_link``, SDP calls, time, FK errors, and the nonlinear result when asked:
``reached`` within ``POS_TOL`` and its ``residual``), ``counts``, ``tolerance`` (``position``: the
``POS_TOL`` m of every outcome; ``contradictions``: targets proved unreachable that least squares
reached, 0 by construction), ``mean_time``; and ``reach.png`` (the posture for up to 3 targets, else the map).
Past the run's deadline (or on SIGINT / SIGTERM) the target in progress is dropped: status
``timeout`` / ``interrupted``, the answers finished so far, ``n_targets_asked``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..result import draw, header, with_files, write_result
from ..status import NUMERICAL_FAILURE, REACHABLE, UNKNOWN, UNREACHABLE

MAX_TARGETS = 1_000_000  # per run: the targets alone take 24 B each, and every one is an IK solve (~0.1-1 s)
KEYS = {"target", "targets", "box_lower", "box_upper", "samples", "grid", "sample_seed", "part", "parts", "max_iter",
        "restarts", "nonlinear_starts", "seed"}


def parse_robot(doc: dict, source: str, r_top, base_dir: Path | None = None):
    """(chain, palm_link, urdf path) from the ``[robot]`` table; a relative ``urdf`` is against
    ``base_dir`` (default: the folder of ``source``)."""
    from ..config.search import _Reader
    from ..errors import InputError
    from .chain import load_urdf
    from .models import BUILTIN_URDF, PALM_LINK

    r = _Reader(r_top.table("robot"), "robot", source)
    r.allow({"urdf", "palm_link"})
    urdf = r.t.get("urdf")
    if urdf is None:
        path = BUILTIN_URDF
    else:
        if not isinstance(urdf, str):
            raise r.err("urdf", f"must be a path string, got {urdf!r}")
        path = Path(urdf)
        if not path.is_absolute():
            path = (Path(source).parent if base_dir is None else Path(base_dir)) / path
    try:
        chain = load_urdf(path)
    except InputError as e:
        raise InputError(e.detail, source=source, field="robot.urdf") from None
    palm = r.string("palm_link", PALM_LINK)
    if palm not in chain.links:
        raise r.err("palm_link", f"no link {palm!r} in {path} (links: {', '.join(chain.links)})")
    return chain, palm, path


def _too_many(n: float) -> str:
    return (f"{n:.3g} targets: at most {MAX_TARGETS:,} per run ({n * 24 / 1e9:.3g} GB for the targets alone, and "
            "each is an IK solve of ~0.1-1 s); split a map over runs with part/parts or a sweep")


def parse_reach(doc: dict, source: str, base_dir: Path | None = None):
    from ..config.search import _Reader
    from ..validate import check_document_numbers

    check_document_numbers(doc, source)
    top = _Reader(doc, "", source)
    top.allow({"name", "job", "robot", "reach", "output"})
    chain, palm, path = parse_robot(doc, source, top, base_dir)
    r = _Reader(top.table("reach"), "reach", source)
    r.allow(KEYS)
    given = [k for k in ("target", "targets", "box_lower") if k in r.t]
    if len(given) != 1:
        raise r.err("target", "give exactly one of target, targets, or box_lower/box_upper + samples")
    if "target" in r.t:
        T = r.array("target", ndim=1, width=3)[None, :]
    elif "targets" in r.t:
        T = r.array("targets", ndim=2, width=3)
    else:
        lo, hi = r.array("box_lower", ndim=1, width=3), r.array("box_upper", ndim=1, width=3)
        if not np.all(hi > lo):
            raise r.err("box_upper", "must exceed box_lower in every coordinate")
        if "grid" in r.t:
            if "samples" in r.t:
                raise r.err("grid", "give samples or grid, not both")
            g = r.array("grid", ndim=1, width=3)
            if not np.all((g >= 1) & (g == np.round(g))):
                raise r.err("grid", "must be three positive integers")
            if float(np.prod(g)) > MAX_TARGETS:
                raise r.err("grid", _too_many(float(np.prod(g))))
            axes = [np.linspace(a, b, int(k)) if k > 1 else np.array([(a + b) / 2]) for a, b, k in zip(lo, hi, g)]
            T = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        else:
            n = r.number("samples", 1000, integer=True, positive=True)
            if n > MAX_TARGETS:
                raise r.err("samples", _too_many(n))
            rng = np.random.default_rng(r.number("sample_seed", 0, integer=True, nonneg=True))
            T = rng.uniform(lo, hi, size=(n, 3))
    parts = r.number("parts", 1, integer=True, positive=True)
    part = r.number("part", 0, integer=True, nonneg=True)
    if part >= parts:
        raise r.err("part", f"must be < parts = {parts}")
    idx = np.arange(len(T))[part::parts]
    opts = {"max_iter": r.number("max_iter", 15, integer=True, positive=True),
            "restarts": r.number("restarts", 4, integer=True, positive=True),
            "seed": r.number("seed", 0, integer=True, nonneg=True)}
    nl = r.number("nonlinear_starts", 0, integer=True, nonneg=True)
    out = _Reader(top.table("output"), "output", source)
    out.allow({"plot"})
    return chain, palm, path, T[idx], idx, opts, nl, out.boolean("plot", True)


@dataclass
class ReachRun:
    """The result of a reach job (:mod:`rexfs.result`): one answer per target finished (the
    module docstring), their ``counts`` by outcome and the aggregate ``status``
    (:func:`rexfs.status.aggregate`; timeout / interrupted when stopped)."""

    name: str
    status: str
    message: str
    urdf: str
    palm_link: str
    answers: list
    n_targets_asked: int
    counts: dict
    tolerance: dict
    config: dict
    timings: dict
    run: dict | None = None
    files: dict = field(default_factory=dict)
    plot_error: str | None = None

    @property
    def counters(self) -> dict:
        return {"targets": len(self.answers), "sdp_calls": sum(int(a["sdp_calls"]) for a in self.answers)}

    def to_dict(self) -> dict:
        times = [a["time"] for a in self.answers]
        out = {**header(self.name, "reach", self.run), "status": self.status, "urdf": self.urdf,
               "palm_link": self.palm_link, "n_targets": len(self.answers), "n_targets_asked": self.n_targets_asked,
               "counts": self.counts, "tolerance": self.tolerance,
               "mean_time": float(np.mean(times)) if times else None,
               "median_time": float(np.median(times)) if times else None,
               "message": self.message, "answers": self.answers, "config": self.config,
               "counters": self.counters, "timings": self.timings}
        return with_files(out, self.files, self.plot_error)


def run_reach(doc: dict, source: str, out_dir: Path, name: str, extra: dict | None = None, progress=None,
              deadline: float | None = None) -> ReachRun:
    """Parse ``doc`` (:func:`parse_reach`) and answer it (:func:`run_parsed`)."""
    return run_parsed(parse_reach(doc, source), doc, source, out_dir, name, extra=extra, progress=progress,
                      deadline=deadline)


def run_parsed(parsed: tuple, doc: dict, source: str, out_dir: Path, name: str, extra: dict | None = None,
               progress=None, deadline: float | None = None) -> ReachRun:
    """Answer every target of ``parsed`` (what :func:`parse_reach` returned for ``doc``); ``deadline``
    (``time.monotonic()``, or the enclosing ``time_limit`` scope's) stops it between SDP calls,
    keeping the answers finished."""
    from ..search.progress import SearchStopped, time_limit
    from ..status import aggregate
    from .ik import POS_TOL, IKProblem
    from .models import display_path
    from .nonlinear_ik import nonlinear_ik

    chain, palm, path, T, idx, opts, nl, plot = parsed
    t0 = time.perf_counter()
    prob = IKProblem(chain, palm)
    urdf = display_path(path)
    answers, stopped = [], None
    for k, (i, t) in enumerate(zip(idx, T)):
        try:
            with time_limit(deadline):
                res = prob.solve(t, **opts)
        except SearchStopped as e:
            stopped = e
            break
        a = {"index": int(i), "target": [float(v) for v in t], "urdf": urdf, "palm_link": palm, **res.to_dict()}
        if nl:
            t1 = time.perf_counter()
            ang, used, resid = nonlinear_ik(chain, palm, t, starts=nl, seed=int(i))
            a["nonlinear"] = {"reached": ang is not None, "starts": used, "time": time.perf_counter() - t1,
                              "residual": resid, "joint_angles": ang}
        answers.append(a)
        if progress:
            progress(k + 1, len(T))
    counts = {o: sum(a["outcome"] == o for a in answers) for o in (REACHABLE, UNREACHABLE, UNKNOWN,
                                                                   NUMERICAL_FAILURE)}
    tolerance = {"position": POS_TOL}  # one tolerance for reachable, unreachable and the cross-check
    if nl:  # a least-squares posture within the tolerance of a target proved unreachable: must be 0
        tolerance["contradictions"] = sum(a["outcome"] == UNREACHABLE and a["nonlinear"]["reached"] for a in answers)
    message = ", ".join([f"{v} {k}" for k, v in counts.items() if v]
                        + ([f"{stopped} after {len(answers)}/{len(T)} targets"] if stopped else []))
    result = ReachRun(name, aggregate(a["outcome"] for a in answers) if stopped is None else stopped.status,
                      message, urdf, palm, answers, len(T), counts, tolerance, {"path": source, "document": doc},
                      {"wall": time.perf_counter() - t0}, extra)
    if plot and answers:
        def draw_reach(path):
            from ..viz.robot import plot_posture, plot_reach_map

            if len(answers) <= 3:
                postures = [(a["joint_angles"], f"target {j}", c) for j, (a, c) in
                            enumerate(zip(answers, ("0.2", "tab:purple", "tab:brown"))) if a["joint_angles"]]
                plot_posture(path, chain, postures, targets=T,
                             title=f"{name}: " + ", ".join(a["outcome"] for a in answers))
            else:
                plot_reach_map(path, T, [a["outcome"] for a in answers], [a["sdp_calls"] for a in answers],
                               title=f"{name}: {message}")

        result.files, result.plot_error = draw(out_dir / "reach.png", draw_reach)
    return write_result(result, out_dir)
