"""``job = "reach"``: palm-centre reachability of a robot (sec. 3.2 / 4.2 of Dai-Majumdar-Tedrake;
the config: :mod:`rexfs.config.reach`).

Writes ``result.json``: ``answers`` (each: ``target``, ``outcome``, ``joint_angles`` by URDF joint
name, ``urdf``, ``palm_link``, SDP calls, time, FK errors, and the nonlinear result when asked:
``reached`` within ``POS_TOL`` and its ``residual``), ``counts``, ``tolerance`` (``position``: the
``POS_TOL`` m of every outcome; ``contradictions``: targets proved unreachable that least squares
reached, 0 by construction), ``mean_time``; ``reach.png`` (the posture for up to 3 targets, else the map)
and the interactive view (``scene.glb``, ``view.html``).
Past the run's deadline (or on SIGINT / SIGTERM) the target in progress is dropped: status
``timeout`` / ``interrupted``, the answers finished so far, ``n_targets_asked``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config.reach import parse_reach
from ..result import JobRecord, draw, write_result
from ..status import NUMERICAL_FAILURE, REACHABLE, UNKNOWN, UNREACHABLE


@dataclass(repr=False)
class ReachRun(JobRecord):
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
    collision: dict | None = None

    job = "reach"

    @property
    def counters(self) -> dict:
        return {"targets": len(self.answers), "sdp_calls": sum(int(a["sdp_calls"]) for a in self.answers)}

    def facts(self) -> dict:
        return {"targets": len(self.answers), "counts": self.counts}

    def to_dict(self) -> dict:
        times = [a["time"] for a in self.answers]
        return self.document({
            "status": self.status, "urdf": self.urdf, "palm_link": self.palm_link, "n_targets": len(self.answers),
            "n_targets_asked": self.n_targets_asked, "counts": self.counts, "tolerance": self.tolerance,
            "collision": self.collision, "mean_time": float(np.mean(times)) if times else None,
            "median_time": float(np.median(times)) if times else None,
            "message": self.message, "answers": self.answers, "config": self.config})


def run_reach(doc: dict, source: str, out_dir: Path, name: str, extra: dict | None = None, progress=None,
              deadline: float | None = None) -> ReachRun:
    """Parse ``doc`` (:func:`parse_reach`) and answer it (:func:`run_parsed`)."""
    return run_parsed(parse_reach(doc, source), doc, source, out_dir, name, extra=extra, progress=progress,
                      deadline=deadline)


def run_parsed(parsed: tuple, doc: dict, source: str, out_dir: Path, name: str, extra: dict | None = None,
               progress=None, deadline: float | None = None) -> ReachRun:
    """Answer every target of ``parsed`` (what :func:`parse_reach` returned for ``doc``); ``deadline``
    (``time.monotonic()``, or the enclosing ``time_limit`` scope's) stops it between SDP calls,
    keeping the answers finished. With collision avoidance on, each ``reachable`` posture is repaired
    and certified collision-free or turned ``unknown`` (:mod:`.reach_collision`); ``unreachable``
    proofs stand, since collision constraints only shrink the set of postures."""
    from ..stopping import Stopped, time_limit
    from ..status import aggregate
    from .ik import POS_TOL, IKProblem
    from .models import display_path
    from .nonlinear_ik import nonlinear_ik
    from .reach_collision import collision_block

    chain, palm, path, T, idx, opts, nl, plot, options = parsed
    t0 = time.perf_counter()
    prob = IKProblem(chain, palm)
    guard, collision = collision_block(chain, palm, options)
    urdf = display_path(path)
    answers, stopped = [], None
    for k, (i, t) in enumerate(zip(idx, T)):
        try:
            with time_limit(deadline):
                res = prob.solve(t, **opts)
        except Stopped as e:
            stopped = e
            break
        a = {"index": int(i), "target": [float(v) for v in t], "urdf": urdf, "palm_link": palm, **res.to_dict()}
        if guard is not None and a["outcome"] == REACHABLE:
            t1 = time.perf_counter()
            angles, block = guard.check(a["joint_angles"], t, prob.verify, seed=int(i))
            block["time"] = time.perf_counter() - t1
            a["time"] += block["time"]
            if angles is None:  # the BMI's posture collides and the local repair found none near it
                a.update(outcome=UNKNOWN, joint_angles=None, position_error=None, message=f"the BMI's posture reaches the target but is "
                         f"not collision-free, {block['reason']} (a local repair: this proves nothing about other "
                         "postures)")
            else:
                a.update(joint_angles=angles, position_error=block["position_error"])
                if block["start"] != "bmi":
                    a["message"] += (f"; the BMI's posture is not collision-free and no repair of it was found, the "
                                     f"posture given is repaired from {block['start']}")
            a["collision"] = block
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
                      {"wall": time.perf_counter() - t0}, run=extra, collision=collision)
    if plot and answers:
        def draw_reach(path):
            from ..viz.robot import plot_posture, plot_reach_map

            if len(answers) <= 3:
                postures = [(a["joint_angles"], f"posture for target {j}", c) for j, (a, c) in
                            enumerate(zip(answers, ("0.2", "tab:purple", "tab:brown"))) if a["joint_angles"]]
                plot_posture(path, chain, postures, targets=T,
                             title=f"{name}: " + ", ".join(a["outcome"] for a in answers))
            else:
                plot_reach_map(path, T, [a["outcome"] for a in answers], [a["sdp_calls"] for a in answers],
                               title=f"{name}: {message}")

        result.files, result.plot_error = draw(out_dir / "reach.png", draw_reach)
        from ..viz.scene import add_view, reach_scene

        add_view(result, out_dir, lambda doc: reach_scene(doc, chain))
    return write_result(result, out_dir)
