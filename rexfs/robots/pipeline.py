"""``job = "grasp"``: the whole pipeline -- candidates -> certified search (top K) -> polish ->
reachability with an arm and a hand -> the best grasp the robot can make (the config:
:mod:`rexfs.config.grasp`).

Reachability of one combination (a decomposition of eq. 18-21 into two BMIs, each solved by
Algorithm 1): (A) the hand alone with a floating palm, each fingertip face on its contact point with
the normals opposed (20-21), every assignment of contacts to fingers; (B) the arm to the palm pose
found by (A), position and orientation. (A) infeasible proves that no palm pose and finger posture
touches these contacts with that assignment; a failed (B) only rejects that palm pose, and (A) is
re-run with a new seed. The assignments are tried in the order of :func:`assignments` (the best
rigid fit of the fingertips first). The chosen answer is verified by forward kinematics of the full
chain, and again by pinocchio on the same URDF (:mod:`rexfs.robots.check`, the ``check`` block; a
posture it refutes is rejected with that reason).

Writes ``result.json``, ``posture.png`` and the interactive view (``scene.glb``, ``view.html``).
Past the run's deadline (or on SIGINT / SIGTERM) the job stops where it is -- in the search (its
anytime answer is the ``search`` block) or between reachability BMIs (the combinations rejected so
far stay) -- with status ``timeout`` / ``interrupted``.
"""

from __future__ import annotations

import itertools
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


def _placed(geometry, position, rotation):
    """The object's mesh in world coordinates (``x_world = rotation x + position``), None without one."""
    if not hasattr(geometry, "to_trimesh"):
        return None
    import trimesh

    mesh = geometry.to_trimesh()
    return trimesh.Trimesh(mesh.vertices @ rotation.T + position, mesh.faces, process=False)


def check_reachable(chain, palm, faces, points, normals, halfspaces=(), attempts: int = 3, seed: int = 0,
                    max_iter: int = 20, restarts: int = 4, clearance: float | None = None, accept=None,
                    link_halfspaces=(), max_assignments: int | None = None, hands=None):
    """Try every assignment of the world ``points`` / outward ``normals`` to ``faces``; returns
    ``(answer or None, tries)`` (``clearance``: :class:`~.ik.IKProblem`'s, for the hand); ``answer`` has
    ``joint_angles`` (all actuated joints), ``assignment`` (face index per contact), ``palm_position``,
    ``palm_rotation``; ``tries`` lists each attempt. The hand's postures come from its BMI (A), or,
    given ``hands(contacts)`` (:meth:`~.clearance.CollisionGuard.hand_postures`), from the floating
    hand's collision-free search (:mod:`.floating`) instead. ``accept(angles, contacts) -> (angles or
    None, block)`` (:meth:`~.clearance.CollisionGuard.accept`) turns a verified posture into a
    collision-free one or rejects it; its block is the answer's ``collision``. ``link_halfspaces``:
    both BMIs' (:class:`~.ik.IKProblem`), e.g. the links above a table; ``max_assignments``: only the
    first of :func:`assignments` (None: all)."""
    from .ik import REACHABLE, Contact, IKProblem

    tries = []
    hs = [(h[:3], h[3]) for h in np.asarray(halfspaces, float).reshape(-1, 4)]
    arm = _arm_problem(chain, palm, link_halfspaces)
    above = {j.name for j in chain.path_to(palm)}  # the arm's joints: the palm pose's
    for perm in assignments(chain, palm, faces, points)[:max_assignments]:
        contacts = [Contact(faces[perm[i]], points[i], normals[i]) for i in range(len(points))]
        if hands is None:
            hand = IKProblem(chain, None, contacts, hs, base_link=palm, clearance=clearance,
                             link_halfspaces=link_halfspaces)
            found = _bmi_postures(hand, attempts, seed, max_iter, restarts)
        else:
            found = _floating_postures(hands(contacts))
        for a, (t, pose) in enumerate(found):
            t = {"assignment": list(perm), "attempt": a, **t}
            tries.append(t)
            if pose is None:
                continue
            Rb, pb, fingers = pose
            rb = arm.solve(pb, Rb, max_iter=max_iter, restarts=restarts, seed=seed + a)
            t.update(arm=rb.outcome, arm_sdp_calls=rb.sdp_calls, time=t["time"] + rb.time)
            if rb.outcome != REACHABLE:
                continue
            angles = dict(rb.joint_angles)
            angles.update({n: v for n, v in fingers.items() if n in angles and n not in above})
            for j in chain.joints:
                if j.mimic is not None:
                    angles[j.name] = chain.mimicked(j, angles)
            block = None
            if accept is not None and IKProblem(chain, None, contacts).verify(angles)[0]:
                repaired, block = accept(angles, contacts)
                t["collision"] = {k: block[k] for k in ("repair", "reason") if k in block}
                if repaired is None:
                    t["reason"] = block["reason"]
                    continue
                angles = repaired
            ok, perr, nerr, why = IKProblem(chain, None, contacts).verify(angles)  # full chain from the root
            palm_pose = chain.fk(angles)[palm]
            if not ok or any(h @ palm_pose[1] < d - 1e-7 for h, d in hs):
                t["reason"] = f"full-chain check failed: {why or 'palm half-space violated'}"
                continue
            answer = {"joint_angles": angles, "assignment": list(perm), "palm_position": palm_pose[1].tolist(),
                      "palm_rotation": palm_pose[0].tolist(), "position_error": perr, "normal_error": nerr}
            return ({**answer, "collision": block} if block is not None else answer), tries
    return None, tries


_ARM = []  # the last arm BMI built: (chain, palm, link_halfspaces, problem)


def _arm_problem(chain, palm, link_halfspaces):
    """The arm's BMI to a palm pose (B), built once for a chain, palm and table (tens of ms each) and
    reused by every combination the pipeline tries."""
    from .ik import IKProblem

    if not (_ARM and _ARM[0] is chain and _ARM[1] == palm and _ARM[2] is link_halfspaces):
        _ARM[:] = [chain, palm, link_halfspaces,
                   IKProblem(chain, palm, orientation=True, link_halfspaces=link_halfspaces)]
    return _ARM[3]


def _bmi_postures(hand, attempts, seed, max_iter, restarts):
    """The hand BMI's postures (A): per attempt ``(try, (R_palm, p_palm, joints) or None)``; an
    infeasible relaxation ends the assignment (a proof)."""
    from .ik import REACHABLE, UNREACHABLE

    for a in range(attempts):
        ra = hand.solve(None, max_iter=max_iter, restarts=restarts, seed=seed + 97 * a)
        t = {"hand": ra.outcome, "hand_sdp_calls": ra.sdp_calls, "time": ra.time}
        if ra.outcome == UNREACHABLE:
            yield {**t, "reason": "hand relaxation infeasible for this assignment (proof)"}, None
            return
        yield t, ((*ra.base_pose, ra.joint_angles) if ra.outcome == REACHABLE else None)


def _floating_postures(found):
    """The floating hand's collision-free postures (:meth:`~.clearance.CollisionGuard.hand_postures`)
    as tries: ``hand`` "reachable" with a posture, "unknown" without (a local search proves nothing)."""
    for pose, rep in found:
        t = {"hand": "reachable" if pose is not None else "unknown", "floating": rep.to_dict(), "time": rep.time}
        yield ({**t, "reason": f"collision: the floating hand: {rep.message}"} if pose is None else t), pose


def assignments(chain, palm, faces, points) -> list:
    """Every assignment of contacts to fingers (``perm[i]``: the finger of contact ``i``), most
    promising first: ordered by how well the fingertips of the hand at mid-range joint angles fit
    the contact points after the best rigid motion (Kabsch's RMS residual). Only the order of the
    tries changes: every assignment is still tried before a combination is rejected."""
    mid = {j.name: (j.lower + j.upper) / 2 for j in chain.joints if j.kind != "fixed"}
    poses = chain.fk(mid)
    tips = np.array([poses[f.link][0] @ _centre(f) + poses[f.link][1] for f in faces])
    x = np.asarray(points, float)
    x = x - x.mean(0)

    def residual(perm):
        y = tips[list(perm)] - tips[list(perm)].mean(0)
        u, s, vt = np.linalg.svd(y.T @ x)  # min over rotations R of |R y - x|^2 = |x|^2 + |y|^2 - 2 (s1 + s2 +- s3)
        s[-1] *= np.sign(np.linalg.det(u @ vt))
        return float(max((x * x).sum() + (y * y).sum() - 2 * s.sum(), 0.0))

    return sorted(itertools.permutations(range(len(faces))), key=residual)


def _centre(face):
    """A fingertip's reference point in its link frame: a sphere's centre, a face's centroid."""
    return face.centre if hasattr(face, "centre") else face.vertices.mean(0)


def _reason(tries, n_faces: int) -> str:
    """Why a combination was rejected, from its tries (proofs named as such)."""
    n_perm = len(list(itertools.permutations(range(n_faces))))
    hand_proofs = sum(t.get("hand") == "unreachable" for t in tries)
    if hand_proofs == n_perm:
        return f"unreachable (proof): the hand relaxation is infeasible for all {n_perm} finger assignments"
    if tries and all("floating" in t and t["hand"] != "reachable" for t in tries):
        return (f"no collision-free posture of the hand found from {len(tries)} palm starts (a local search: "
                "not a proof)")
    poses = [t for t in tries if t.get("hand") == "reachable"]
    if poses and all(t.get("arm") == "unreachable" for t in poses):
        return (f"the arm provably cannot reach any of the {len(poses)} palm poses the hand BMI found "
                "(other palm poses untested)")
    if any(t.get("arm") == "numerical_failure" or t.get("hand") == "numerical_failure" for t in tries):
        return "solver failure (numerical_failure) in a reachability BMI"
    return "no verified posture found (unknown)"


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


def _random_top(problem, K: int, job, prep):
    """``(evaluation, drawn, top)`` for ``[pipeline] order = "random"``: combinations drawn uniformly
    (seed ``job.seed``), kept when their Subproblem 1 is feasible and the hand's reach test passes,
    until K are kept (or :data:`RANDOM_DRAWS` drawn): the baseline that the certified ranking is
    measured against. ``top`` entries as the ranking's, ``rank`` the order drawn."""
    from ..search.common import evaluate
    from .clearance import hand_compatible, reach_balls

    balls = reach_balls(job.chain, job.palm, job.faces)
    c = problem.candidates
    world = c.points @ prep.rotation.T + prep.position
    rng = np.random.default_rng(job.seed)
    top, seen, drawn = [], set(), 0
    while len(top) < K and drawn < RANDOM_DRAWS:
        idx = tuple(sorted(int(i) for i in rng.choice(c.n, problem.fingers, replace=False)))
        drawn += 1
        if idx in seen or not hand_compatible(world[list(idx)], balls):
            continue
        seen.add(idx)
        ev = evaluate(problem, idx, total=False)
        if ev.rho is not None and np.isfinite(ev.rho):
            top.append({"rank": len(top) + 1, "rho": float(ev.rho), "contacts": list(idx)})
    return drawn, top


def _compatible_top(problem, cfg, K: int, job, prep):
    """``(search result, ranked, top)``: the K best combinations that pass the hand's reach test
    (:func:`~.clearance.hand_compatible`), best first, from the search's certified ranking taken 4x
    deeper each time (up to ``TOP_LIMIT``) until K pass or none are left. Since the ranking is exact,
    the first that passes is the optimum among the combinations the hand can make."""
    from ..search import solve
    from .clearance import hand_compatible, reach_balls

    balls = reach_balls(job.chain, job.palm, job.faces)
    c = problem.candidates
    world = c.points @ prep.rotation.T + prep.position
    depth = K
    while True:
        res = solve(problem, cfg.method, tol=cfg.tol, progress=False, criterion=cfg.criterion, top=depth)
        ranked = res.extra.get("top") or ([{"rank": 1, "rho": res.rho, "contacts": list(res.contacts)}]
                                          if res.rho is not None and res.status in ("optimal",) else [])
        top = [e for e in ranked if hand_compatible(world[list(e["contacts"])], balls)][:K]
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
    between reachability BMIs."""
    from ..refine.polish import polish
    from ..search.progress import SearchStopped, time_limit
    from ..status import INFEASIBLE, INTERRUPTED, TIMEOUT, UNREACHABLE
    from .clearance import prepare
    from .ik import REACHABLE
    from .models import display_path

    cfg, chain, palm, faces, K = job.cfg, job.chain, job.palm, job.faces, job.top
    t0 = time.perf_counter()
    prep = prepare(job)
    problem, pos, R_o, kept = prep.problem, prep.position, prep.rotation, prep.kept
    collision = prep.collision
    accept = prep.guard.accept if prep.guard is not None and prep.guard.shapes else None
    hands = prep.guard.hand_postures if accept is not None and job.collision.hand_search == "floating" else None
    c = job.problem.candidates.subset(kept)
    if problem is None:
        res = Untouchable(f"infeasible: {len(kept)} candidates a fingertip can touch without entering the object or "
                          f"the table, fewer than the {job.problem.fingers} fingers")
    else:
        with time_limit(deadline):
            res, ranked, top = _compatible_top(problem, cfg, K, job, prep)
            if job.order == "random":  # the baseline: random feasible combinations instead of the best
                ranked, top = _random_top(problem, K, job, prep)
    stopped = res.status if res.status in (TIMEOUT, INTERRUPTED) else None
    if not top and res.rho is not None and stopped is None and ranked == 0:
        top = [{"rank": 1, "rho": res.rho, "contacts": list(res.contacts)}]
    top = [{**e, "contacts": [int(kept[i]) for i in e["contacts"]]} for e in top]  # the job's candidate numbers
    t_search = time.perf_counter() - t0
    chosen, rejected, check = None, [], None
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
        world_p = pts @ R_o.T + pos
        world_n = nrm @ R_o.T
        try:
            with time_limit(deadline):
                ans, tries = check_reachable(chain, palm, faces, world_p, world_n, job.halfspaces, job.attempts,
                                             accept=accept, hands=hands, link_halfspaces=prep.link_halfspaces,
                                             **job.ik_options)
        except SearchStopped as e:
            stopped = e.status
            break
        item = {"rank": int(entry.get("rank", len(rejected) + 1)), "rho": rho, "contacts": orig,
                "contact_points": world_p.tolist(), "contact_normals": world_n.tolist(), "polished": polished,
                "tries": tries, **({"fallback": True} if entry.get("fallback") else {})}
        if ans is not None:
            check = _check(job, chain, faces, ans, world_p, world_n)
            if ans.get("collision") is not None:
                check["collision"] = ans["collision"].pop("check")
            if check["ok"] is False:
                ans, item["reason"], item["check"] = None, f"pinocchio check failed: {check['message']}", check
        if ans is None:
            item.setdefault("reason", _reason(tries, len(faces)))
            rejected.append(item)
            if progress:
                progress(len(rejected), len(top))
            if not queue and not fell_back and res.status == "optimal":  # the ranking's top K all failed
                fell_back = True
                with time_limit(deadline):
                    drawn = sorted(_random_top(problem, job.fallback, job, prep)[1], key=lambda e: e["rho"])
                queue = [{**e, "rank": len(top) + k + 1, "fallback": True,
                          "contacts": [int(kept[i]) for i in e["contacts"]]} for k, e in enumerate(drawn)]
            continue
        chosen = {**item, **ans, "outcome": REACHABLE, "target": ans["palm_position"],
                  "finger_faces": [faces[k].link for k in ans["assignment"]]}
        if accept is not None:  # pregrasp -> grasp -> squeeze for a position-controlled hand (.squeeze)
            from .ik import Contact
            from .squeeze import squeeze_postures

            contacts = [Contact(faces[k], x, n) for k, x, n in zip(ans["assignment"], world_p, world_n)]
            chosen["postures"] = squeeze_postures(prep.guard, contacts, ans["joint_angles"], c.mu[idx], rho,
                                                    problem.wrench_set.transformed(R_o, pos))
        break
    if progress:
        progress(len(rejected) + (chosen is not None), len(rejected) + (chosen is not None))
    urdf = display_path(job.urdf)
    out_of_reach = problem is not None and not top and res.status == "optimal" and ranked < TOP_LIMIT
    status = REACHABLE if chosen else (INFEASIBLE if res.status == INFEASIBLE or out_of_reach else UNREACHABLE)
    if stopped and not chosen:
        status = stopped
    search = {"status": res.status, "rho": res.rho, "top": top, "time": t_search, "candidates": int(c.n),
              "ranked": ranked if problem is not None else 0, "hand_compatible": len(top), "order": job.order,
              "fallback": job.fallback}
    if stopped and res.status == stopped:  # the search's anytime answer
        search.update(contacts=[int(kept[i]) for i in res.contacts], lower_bound=res.extra["lower_bound"],
                      gap=res.extra["gap"])
    message = (f"none of the top {len(top)} combinations is reachable; the fallback's random feasible combination "
               f"{chosen['rank'] - len(top)} (lowest rho first) is: rho = {chosen['rho']:.4g} (the certified optimum "
               f"{res.rho:.4g})" if chosen and chosen.get("fallback") else
               f"rank {chosen['rank']} reachable, rho = {chosen['rho']:.4g}" if chosen else
               f"{stopped} after {len(rejected)} combinations rejected" if stopped else
               res.message if problem is None else
               f"infeasible for the hand (proof): none of the {ranked} combinations that balance W_R has its contacts "
               "within the fingertips' reach of each other" if out_of_reach else
               f"none of the {ranked} best combinations passes the hand's reach test" if not top else
               f"none of the top {len(top)} combinations is reachable")
    result = GraspRun(name, status, message, urdf, palm, search, chosen, rejected,
                      {"position": pos.tolist(), "rotation": R_o.tolist()}, {"path": source, "document": doc},
                      {"wall": time.perf_counter() - t0}, check if chosen else None, run=extra, collision=collision)
    c = job.problem.candidates
    if cfg.plot and chosen:
        mesh = _placed(job.problem.geometry, pos, R_o)

        def draw_posture(path):
            from ..viz.robot import plot_posture

            plot_posture(path, chain, [(chosen["joint_angles"], f"rank {chosen['rank']}", "0.2")],
                         faces=faces, mesh=mesh, contacts=np.array(chosen["contact_points"]),
                         title=f"{name}: rank {chosen['rank']}, rho = {chosen['rho']:.4g} N",
                         zoom=(np.mean(chosen["contact_points"], axis=0), 0.12))

        result.files, result.plot_error = draw(out_dir / "posture.png", draw_posture)
        from ..viz.scene import add_view, grasp_scene

        add_view(result, out_dir, lambda doc: grasp_scene(doc, chain, faces, mesh, c.mu[chosen["contacts"]]))
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out_dir / CONFIG, tomli_w.dumps(resolve_paths(doc, job.base_dir)))
    result.files = {**(result.files or {}), "config": CONFIG}
    return write_result(result, out_dir)
