"""``job = "grasp"``: the whole pipeline -- candidates -> certified search (top K) -> polish ->
reachability with an arm and a hand -> the best grasp the robot can make (the config:
:mod:`rexfs.config.grasp`).

Reachability of one combination: :mod:`.reachability` (two BMIs, the hand's and the arm's, then
the collision-free posture and the checks).

Writes ``result.json``, ``posture.png`` and the interactive view (``scene.glb``, ``view.html``).
Past the run's deadline (or on SIGINT / SIGTERM) the job stops where it is -- in the search (its
anytime answer is the ``search`` block) or between reachability BMIs (the combinations rejected so
far stay) -- with status ``timeout`` / ``interrupted``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomli_w

from ..config.common import resolve_paths
from ..config.grasp import GraspJob, parse_grasp
from ..io import write_text_atomic
from ..problem.resolved import CONFIG
from ..result import JobRecord, draw, write_result
from .reachability import Reachability, reason


def _placed(geometry, position, rotation):
    """The object's mesh in world coordinates (``x_world = rotation x + position``), None without one."""
    if not hasattr(geometry, "to_trimesh"):
        return None
    import trimesh

    mesh = geometry.to_trimesh()
    return trimesh.Trimesh(mesh.vertices @ rotation.T + position, mesh.faces, process=False)


def _check(job, chain, faces, ans, points, normals) -> dict:
    """The ``check`` block of an answer (:func:`rexfs.robots.check.check_posture`): pinocchio's
    forward kinematics of the posture on the same URDF; ``ok`` None when pinocchio is not installed."""
    from .check import check_posture
    from .ik import Contact

    contacts = [Contact(faces[k], p, n) for k, p, n in zip(ans["assignment"], points, normals)]
    mimics = [(j.name, *j.mimic) for j in chain.joints if j.mimic is not None]
    try:
        return check_posture(job.urdf, ans["joint_angles"], contacts, mimics)
    except ImportError:
        return {"library": "pinocchio", "ok": None, "message": "not checked: pinocchio is not installed "
                "(pip install 'rexfs[robots]')"}


@dataclass(repr=False)
class GraspRun(JobRecord):
    """The result of a grasp job (:mod:`rexfs.result`): the ``search`` block (its status, rho, the top K
    and, stopped in the search, its anytime answer), the ``chosen`` grasp (None: status unreachable,
    infeasible, or the stop's), every combination ``rejected`` with its reason, the object pose and
    the ``check`` of the chosen posture by pinocchio (:mod:`rexfs.robots.check`; None without one)."""

    name: str
    status: str
    message: str
    urdf: str
    palm_link: str
    search: dict
    chosen: dict | None
    rejected: list
    object_pose: dict
    config: dict
    timings: dict
    check: dict | None = None
    collision: dict | None = None

    job = "grasp"

    @property
    def rho(self) -> float | None:
        return self.chosen["rho"] if self.chosen else None

    @property
    def counters(self) -> dict:
        return {"combinations_checked": len(self.rejected) + (self.chosen is not None), "rejected": len(self.rejected)}

    def facts(self) -> dict:
        return {"rho": "None" if self.rho is None else f"{self.rho:.4g} N",
                "contacts": None if self.chosen is None else self.chosen.get("contacts")}

    def to_dict(self) -> dict:
        return self.document({
            "status": self.status, "rho": self.rho, "urdf": self.urdf, "palm_link": self.palm_link,
            "search": self.search, "chosen": self.chosen, "rejected": self.rejected,
            "object_pose": self.object_pose, "check": self.check, "collision": self.collision,
            "message": self.message, "config": self.config})


@dataclass(frozen=True)
class Untouchable:
    """The search's answer when fewer candidates than fingers are left that a fingertip can touch
    without entering the object or the table (:func:`~.clearance.touchable`): no combination exists."""

    message: str
    status: str = "infeasible"
    rho: None = None
    contacts: tuple = ()
    extra: dict = field(default_factory=dict)


TOP_LIMIT = 256  # the most combinations the search ranks to find the top K the hand can make


RANDOM_DRAWS = 20000  # combinations drawn at most for the random order's K feasible ones


def _squeezes(job, points, normals, mu) -> float | None:
    """The combination's grip share (:func:`~.squeeze.grip_share`, world ``points`` and outward
    ``normals``) when it is below ``[pipeline] min_grip``, else None (it passes)."""
    if job.min_grip <= 0:
        return None
    from .squeeze import grip_share

    share = grip_share(points, normals, mu)
    return share if share < job.min_grip else None


def _reach_test(job, prep):
    """``test(idx) -> bool``: the hand's reach test of the touchable candidates ``idx`` at the object's
    pose (:func:`~.clearance.reach_test`), the tip spheres kept apart as the collision model keeps
    them (collision avoidance on)."""
    from .clearance import reach_test

    c = prep.problem.candidates
    world, normals = c.points @ prep.rotation.T + prep.position, c.normals @ prep.rotation.T
    guard = prep.guard if prep.guard is not None and prep.guard.shapes else None
    test = reach_test(job.chain, job.palm, job.faces, None if guard is None else guard.model.excluded,
                      guard is not None and guard.self_collision)
    return lambda idx: test(world[list(idx)], normals[list(idx)])


def _random_top(problem, K: int, job, prep):
    """``(evaluation, drawn, top)`` for ``[pipeline] order = "random"``: combinations drawn uniformly
    (seed ``job.seed``), kept when their Subproblem 1 is feasible and the hand's reach test and the
    squeeze test (``min_grip``, :func:`_squeezes`) pass, until K are kept (or :data:`RANDOM_DRAWS`
    drawn): the baseline that the certified ranking is measured against. ``top`` entries as the
    ranking's, ``rank`` the order drawn."""
    from ..search.common import evaluate

    reaches = _reach_test(job, prep)
    c = problem.candidates
    world = c.points @ prep.rotation.T + prep.position
    rng = np.random.default_rng(job.seed)
    top, seen, drawn = [], set(), 0
    while len(top) < K and drawn < RANDOM_DRAWS:
        idx = tuple(sorted(int(i) for i in rng.choice(c.n, problem.fingers, replace=False)))
        drawn += 1
        if idx in seen or not reaches(idx):
            continue
        seen.add(idx)
        ev = evaluate(problem, idx, total=False)
        if ev.rho is None or not np.isfinite(ev.rho):
            continue
        if _squeezes(job, world[list(idx)], c.normals[list(idx)] @ prep.rotation.T, c.mu[list(idx)]) is None:
            top.append({"rank": len(top) + 1, "rho": float(ev.rho), "contacts": list(idx)})
    return drawn, top


def _compatible_top(problem, cfg, K: int, job, prep):
    """``(search result, ranked, top)``: the K best combinations that pass the hand's reach test
    (:func:`~.clearance.hand_compatible`), best first, from the search's certified ranking taken 4x
    deeper each time (up to ``TOP_LIMIT``) until K pass or none are left. Since the ranking is exact,
    the first that passes is the optimum among the combinations the hand can make."""
    from ..search import solve

    reaches = _reach_test(job, prep)
    depth = K
    while True:
        res = solve(problem, cfg.method, tol=cfg.tol, progress=False, criterion=cfg.criterion, top=depth)
        ranked = res.extra.get("top") or ([{"rank": 1, "rho": res.rho, "contacts": list(res.contacts)}]
                                          if res.rho is not None and res.status in ("optimal",) else [])
        top = [e for e in ranked if reaches(e["contacts"])][:K]
        if len(top) >= K or len(ranked) < depth or depth >= TOP_LIMIT or res.status not in ("optimal",):
            return res, len(ranked), top
        depth = min(4 * depth, TOP_LIMIT)


def run_grasp(doc: dict, source: str, out_dir: Path, name: str, extra: dict | None = None, progress=None,
              deadline: float | None = None) -> GraspRun:
    """Parse ``doc`` (:func:`parse_grasp`) and run it (:func:`run_parsed`)."""
    return run_parsed(parse_grasp(doc, source), doc, source, out_dir, name, extra=extra, progress=progress,
                      deadline=deadline)


def run_parsed(job: GraspJob, doc: dict, source: str, out_dir: Path, name: str, extra: dict | None = None,
               progress=None, deadline: float | None = None) -> GraspRun:
    """The pipeline (module docstring) of ``job`` (:func:`parse_grasp` of ``doc``); ``deadline``
    (``time.monotonic()``, or the enclosing ``time_limit`` scope's) stops it in the search or
    between reachability BMIs. One step each: the ranked search (:func:`_ranked`), the combinations
    tried in order (:func:`_first_reachable`), the status and message (:func:`_outcome`), the files."""
    from .clearance import prepare
    from .models import display_path

    t0 = time.perf_counter()
    prep = prepare(job)
    res, ranked, top = _ranked(job, prep, deadline)
    t_search = time.perf_counter() - t0
    trial = _first_reachable(job, prep, res, top, progress, deadline)
    status, message = _outcome(job, prep, res, ranked, top, trial)
    search = {"status": res.status, "rho": res.rho, "top": top, "time": t_search, "candidates": int(len(prep.kept)),
              "ranked": ranked, "hand_compatible": len(top), "order": job.order, "fallback": job.fallback}
    if trial.stopped and res.status == trial.stopped:  # the search's anytime answer
        search.update(contacts=[int(prep.kept[i]) for i in res.contacts], lower_bound=res.extra["lower_bound"],
                      gap=res.extra["gap"])
    result = GraspRun(name, status, message, display_path(job.urdf), job.palm, search, trial.chosen, trial.rejected,
                      {"position": prep.position.tolist(), "rotation": prep.rotation.tolist()},
                      {"path": source, "document": doc}, {"wall": time.perf_counter() - t0},
                      trial.check if trial.chosen else None, run=extra, collision=prep.collision)
    if job.cfg.plot and trial.chosen:
        _draw(result, job, prep, out_dir, name)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out_dir / CONFIG, tomli_w.dumps(resolve_paths(doc, job.base_dir)))
    result.files = {**(result.files or {}), "config": CONFIG}
    return write_result(result, out_dir)


def _ranked(job: GraspJob, prep, deadline) -> tuple:
    """``(search result, ranked, top)``: the search's ranking of the touchable candidates' combinations
    (:func:`_compatible_top`, or :func:`_random_top` for ``order = "random"``), ``top`` in the job's
    candidate numbers; an :class:`Untouchable` answer when fewer candidates than fingers are left."""
    from ..status import INTERRUPTED, TIMEOUT
    from ..stopping import time_limit

    problem, kept = prep.problem, prep.kept
    if problem is None:
        return (Untouchable(f"infeasible: {len(kept)} candidates a fingertip can touch without entering the object "
                            f"or the table, fewer than the {job.problem.fingers} fingers"), 0, [])
    with time_limit(deadline):
        res, ranked, top = _compatible_top(problem, job.cfg, job.top, job, prep)
        if job.order == "random":  # the baseline: random feasible combinations instead of the best
            ranked, top = _random_top(problem, job.top, job, prep)
    if not top and res.rho is not None and res.status not in (TIMEOUT, INTERRUPTED) and ranked == 0:
        top = [{"rank": 1, "rho": res.rho, "contacts": list(res.contacts)}]
    return res, ranked, [{**e, "contacts": [int(kept[i]) for i in e["contacts"]]} for e in top]


@dataclass
class _Trial:
    """What trying the combinations found: the ``chosen`` grasp (None: none), the ``rejected`` ones
    with their reasons, the chosen posture's pinocchio ``check`` and the stop's status (None: not
    stopped)."""

    chosen: dict | None = None
    rejected: list = field(default_factory=list)
    check: dict | None = None
    stopped: str | None = None


def _first_reachable(job: GraspJob, prep, res, top: list, progress, deadline) -> _Trial:
    """The combinations of ``top`` tried in rank order (each polished first when the config asks),
    then, when every one fails and ``[pipeline] fallback`` is set, that many random feasible ones,
    lowest rho first; the first reachable one is chosen, with its postures for a position-controlled
    hand (:mod:`.squeeze`) when collision avoidance is on."""
    from ..refine.polish import polish
    from ..status import INTERRUPTED, TIMEOUT
    from ..stopping import Stopped, time_limit

    cfg, faces, problem, kept = job.cfg, job.faces, prep.problem, prep.kept
    R_o, pos = prep.rotation, prep.position
    accept = prep.guard.accept if prep.guard is not None and prep.guard.shapes else None
    hands = prep.guard.hand_postures if accept is not None and job.collision.hand_search == "floating" else None
    reach = Reachability(job.chain, job.palm, faces, job.halfspaces, job.attempts, accept=accept, hands=hands,
                         link_halfspaces=prep.link_halfspaces, **job.ik_options)
    c = job.problem.candidates.subset(kept)
    trial = _Trial(stopped=res.status if res.status in (TIMEOUT, INTERRUPTED) else None)
    where = {int(k): i for i, k in enumerate(kept)}
    queue, fell_back = list(top), job.fallback == 0 or job.order != "rank"
    while queue:
        entry = queue.pop(0)
        orig = [int(i) for i in entry["contacts"]]
        idx = [where[i] for i in orig]
        pts, nrm, rho, polished = c.points[idx], c.normals[idx], float(entry["rho"]), None
        if cfg.refine:
            pr = polish(problem, idx, **cfg.refine)
            if pr.status == "improved":
                order = [list(pr.contacts).index(i) for i in idx]
                pts, nrm, rho = pr.points[order], pr.normals[order], float(pr.rho)
                polished = {"rho_discrete": float(entry["rho"]), "rho": rho, "moved": pr.moved.tolist()}
        world_p, world_n = pts @ R_o.T + pos, nrm @ R_o.T
        share = _squeezes(job, world_p, world_n, c.mu[idx])
        ans, tries = None, []
        if share is None:
            try:
                with time_limit(deadline):
                    ans, tries = reach.check(world_p, world_n)
            except Stopped as e:
                trial.stopped = e.status
                break
        item = {"rank": int(entry.get("rank", len(trial.rejected) + 1)), "rho": rho, "contacts": orig,
                "contact_points": world_p.tolist(), "contact_normals": world_n.tolist(), "polished": polished,
                "tries": tries, **({"fallback": True} if entry.get("fallback") else {})}
        if share is not None:
            item["reason"] = (f"no squeeze: the contacts' internal forces press every contact by at most {share:.3g} "
                              f"of the largest, below [pipeline] min_grip = {job.min_grip:g} (a position-controlled "
                              "hand holds by squeezing)")
        if ans is not None:
            trial.check = _check(job, job.chain, faces, ans, world_p, world_n)
            if ans.get("collision") is not None:
                trial.check["collision"] = ans["collision"].pop("check")
            if trial.check["ok"] is False:
                ans, item["reason"], item["check"] = None, f"pinocchio check failed: {trial.check['message']}", \
                    trial.check
        chosen = None if ans is None else _chosen(job, prep, item, ans, world_p, world_n, c.mu[idx], rho,
                                                  accept is not None)
        grip = ((chosen or {}).get("postures") or {}).get("grip") or {}
        if job.hold and grip.get("holds") is False:
            ans, item["reason"] = None, ("the hand's stiffness model holds W_R from no grip force at this posture "
                                         "(some vertex leaves a friction pyramid): [pipeline] hold")
            item["postures"] = chosen["postures"]
        if ans is None:
            item.setdefault("reason", reason(tries, len(faces)))
            trial.rejected.append(item)
            if progress:
                progress(len(trial.rejected), len(top))
            if not queue and not fell_back and res.status == "optimal":  # the ranking's top K all failed
                fell_back = True
                with time_limit(deadline):
                    drawn = sorted(_random_top(problem, job.fallback, job, prep)[1], key=lambda e: e["rho"])
                queue = [{**e, "rank": len(top) + k + 1, "fallback": True,
                          "contacts": [int(kept[i]) for i in e["contacts"]]} for k, e in enumerate(drawn)]
            continue
        trial.chosen = chosen
        break
    if progress:
        done = len(trial.rejected) + (trial.chosen is not None)
        progress(done, done)
    return trial


def _chosen(job: GraspJob, prep, item: dict, ans: dict, world_p, world_n, mu, rho: float, collision: bool) -> dict:
    """The chosen grasp's block: the combination tried (``item``), its answer, and with collision
    avoidance on its pregrasp -> grasp -> squeeze postures (:func:`~.squeeze.squeeze_postures`)."""
    from .ik import REACHABLE

    faces = job.faces
    chosen = {**item, **ans, "outcome": REACHABLE, "target": ans["palm_position"],
              "finger_faces": [faces[k].link for k in ans["assignment"]]}
    if collision:  # pregrasp -> grasp -> squeeze for a position-controlled hand (.squeeze)
        from .ik import Contact
        from .squeeze import squeeze_postures

        contacts = [Contact(faces[k], x, n) for k, x, n in zip(ans["assignment"], world_p, world_n)]
        chosen["postures"] = squeeze_postures(prep.guard, contacts, ans["joint_angles"], mu, rho,
                                              prep.problem.wrench_set.transformed(prep.rotation, prep.position))
    return chosen


def _outcome(job: GraspJob, prep, res, ranked: int, top: list, trial: _Trial) -> tuple[str, str]:
    """The run's ``(status, message)``: reachable, infeasible (the search's proof, or no combination
    within the fingertips' reach of each other with their tip spheres apart), unreachable, or the stop's."""
    from ..status import INFEASIBLE, UNREACHABLE
    from .ik import REACHABLE

    chosen, rejected, stopped = trial.chosen, trial.rejected, trial.stopped
    out_of_reach = prep.problem is not None and not top and res.status == "optimal" and ranked < TOP_LIMIT
    status = REACHABLE if chosen else (INFEASIBLE if res.status == INFEASIBLE or out_of_reach else UNREACHABLE)
    if stopped and not chosen:
        status = stopped
    message = (f"none of the top {len(top)} combinations is reachable; the fallback's random feasible combination "
               f"{chosen['rank'] - len(top)} (lowest rho first) is: rho = {chosen['rho']:.4g} (the certified optimum "
               f"{res.rho:.4g})" if chosen and chosen.get("fallback") else
               f"rank {chosen['rank']} reachable, rho = {chosen['rho']:.4g}" if chosen else
               f"{stopped} after {len(rejected)} combinations rejected" if stopped else
               res.message if prep.problem is None else
               f"infeasible for the hand (proof): none of the {ranked} combinations that balance W_R has its contacts "
               "within the fingertips' reach of each other with their tip spheres apart" if out_of_reach else
               f"none of the {ranked} best combinations passes the hand's reach test" if not top else
               f"none of the top {len(top)} combinations is reachable")
    return status, message


def _draw(result: GraspRun, job: GraspJob, prep, out_dir: Path, name: str) -> None:
    """``posture.png`` and the interactive view of the chosen grasp."""
    chosen, chain, faces = result.chosen, job.chain, job.faces
    mesh = _placed(job.problem.geometry, prep.position, prep.rotation)
    mu = job.problem.candidates.mu[chosen["contacts"]]

    def draw_posture(path):
        from ..viz.robot import plot_posture

        plot_posture(path, chain, [(chosen["joint_angles"], f"rank {chosen['rank']}", "0.2")],
                     faces=faces, mesh=mesh, contacts=np.array(chosen["contact_points"]),
                     title=f"{name}: rank {chosen['rank']}, rho = {chosen['rho']:.4g} N",
                     zoom=(np.mean(chosen["contact_points"], axis=0), 0.12))

    result.files, result.plot_error = draw(out_dir / "posture.png", draw_posture)
    from ..viz.scene import add_view, grasp_scene

    add_view(result, out_dir, lambda doc: grasp_scene(doc, chain, faces, mesh, mu))
