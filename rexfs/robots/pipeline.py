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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config.grasp import GraspJob, parse_grasp
from ..result import JobRecord, draw, write_result


def _placed(geometry, position, rotation):
    """The object's mesh in world coordinates (``x_world = rotation x + position``), None without one."""
    if not hasattr(geometry, "to_trimesh"):
        return None
    import trimesh

    mesh = geometry.to_trimesh()
    return trimesh.Trimesh(mesh.vertices @ rotation.T + position, mesh.faces, process=False)


def check_reachable(chain, palm, faces, points, normals, halfspaces=(), attempts: int = 3, seed: int = 0,
                    max_iter: int = 20, restarts: int = 4, clearance: float | None = None):
    """Try every assignment of the world ``points`` / outward ``normals`` to ``faces``; returns
    ``(answer or None, tries)`` (``clearance``: :class:`~.ik.IKProblem`'s, for the hand); ``answer`` has ``joint_angles`` (all actuated joints), ``assignment``
    (face index per contact), ``palm_position``, ``palm_rotation``; ``tries`` lists each attempt."""
    from .ik import REACHABLE, UNREACHABLE, Contact, IKProblem

    tries = []
    hs = [(h[:3], h[3]) for h in np.asarray(halfspaces, float).reshape(-1, 4)]
    arm = IKProblem(chain, palm, orientation=True)
    for perm in assignments(chain, palm, faces, points):
        contacts = [Contact(faces[perm[i]], points[i], normals[i]) for i in range(len(points))]
        hand = IKProblem(chain, None, contacts, hs, base_link=palm, clearance=clearance)
        for a in range(attempts):
            ra = hand.solve(None, max_iter=max_iter, restarts=restarts, seed=seed + 97 * a)
            t = {"assignment": list(perm), "attempt": a, "hand": ra.outcome, "hand_sdp_calls": ra.sdp_calls,
                 "time": ra.time}
            if ra.outcome != REACHABLE:
                tries.append(t)
                if ra.outcome == UNREACHABLE:
                    t["reason"] = "hand relaxation infeasible for this assignment (proof)"
                    break
                continue
            Rb, pb = ra.base_pose
            rb = arm.solve(pb, Rb, max_iter=max_iter, restarts=restarts, seed=seed + a)
            t.update(arm=rb.outcome, arm_sdp_calls=rb.sdp_calls, time=ra.time + rb.time)
            tries.append(t)
            if rb.outcome != REACHABLE:
                continue
            angles = dict(ra.joint_angles)
            for j in chain.path_to(palm):
                if j.kind != "fixed":
                    angles[j.name] = rb.joint_angles[j.name]
            ok, perr, nerr, why = IKProblem(chain, None, contacts).verify(angles)  # full chain from the root
            palm_pose = chain.fk(angles)[palm]
            if not ok or any(h @ palm_pose[1] < d - 1e-7 for h, d in hs):
                t["reason"] = f"full-chain check failed: {why or 'palm half-space violated'}"
                continue
            return {"joint_angles": angles, "assignment": list(perm), "palm_position": palm_pose[1].tolist(),
                    "palm_rotation": palm_pose[0].tolist(), "position_error": perr, "normal_error": nerr}, tries
    return None, tries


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
            "object_pose": self.object_pose, "check": self.check, "message": self.message, "config": self.config})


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
    from ..search import solve
    from ..search.progress import SearchStopped, time_limit
    from ..status import INFEASIBLE, INTERRUPTED, TIMEOUT, UNREACHABLE
    from .ik import REACHABLE
    from .models import display_path

    cfg, problem, chain, palm, faces = job.cfg, job.problem, job.chain, job.palm, job.faces
    pos, R_o, K = job.position, job.rotation, job.top
    t0 = time.perf_counter()
    with time_limit(deadline):
        res = solve(problem, "fast", tol=cfg.tol, progress=False, criterion=cfg.criterion, top=K)
    stopped = res.status if res.status in (TIMEOUT, INTERRUPTED) else None
    top = res.extra.get("top") or ([{"rank": 1, "rho": res.rho, "contacts": list(res.contacts)}]
                                   if res.rho is not None and stopped is None else [])
    t_search = time.perf_counter() - t0
    c = problem.candidates
    chosen, rejected, check = None, [], None
    for entry in top:
        idx = [int(i) for i in entry["contacts"]]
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
                                             **job.ik_options)
        except SearchStopped as e:
            stopped = e.status
            break
        item = {"rank": int(entry.get("rank", len(rejected) + 1)), "rho": rho, "contacts": idx,
                "contact_points": world_p.tolist(), "contact_normals": world_n.tolist(), "polished": polished,
                "tries": tries}
        if ans is not None:
            check = _check(job, chain, faces, ans, world_p, world_n)
            if check["ok"] is False:
                ans, item["reason"], item["check"] = None, f"pinocchio check failed: {check['message']}", check
        if ans is None:
            item.setdefault("reason", _reason(tries, len(faces)))
            rejected.append(item)
            if progress:
                progress(len(rejected), len(top))
            continue
        chosen = {**item, **ans, "outcome": REACHABLE, "target": ans["palm_position"],
                  "finger_faces": [faces[k].link for k in ans["assignment"]]}
        break
    if progress:
        progress(len(rejected) + (chosen is not None), len(rejected) + (chosen is not None))
    urdf = display_path(job.urdf)
    status = REACHABLE if chosen else (INFEASIBLE if res.status == INFEASIBLE else UNREACHABLE)
    if stopped and not chosen:
        status = stopped
    search = {"status": res.status, "rho": res.rho, "top": top, "time": t_search}
    if stopped and res.status == stopped:  # the search's anytime answer
        search.update(contacts=list(res.contacts), lower_bound=res.extra["lower_bound"], gap=res.extra["gap"])
    message = (f"rank {chosen['rank']} reachable, rho = {chosen['rho']:.4g}" if chosen else
               f"{stopped} after {len(rejected)} combinations rejected" if stopped else
               f"none of the top {len(top)} combinations is reachable")
    result = GraspRun(name, status, message, urdf, palm, search, chosen, rejected,
                      {"position": pos.tolist(), "rotation": R_o.tolist()}, {"path": source, "document": doc},
                      {"wall": time.perf_counter() - t0}, check if chosen else None, run=extra)
    if cfg.plot and chosen:
        mesh = _placed(problem.geometry, pos, R_o)

        def draw_posture(path):
            from ..viz.robot import plot_posture

            plot_posture(path, chain, [(chosen["joint_angles"], f"rank {chosen['rank']}", "0.2")],
                         faces=faces, mesh=mesh, contacts=np.array(chosen["contact_points"]),
                         title=f"{name}: rank {chosen['rank']}, rho = {chosen['rho']:.4g} N",
                         zoom=(np.mean(chosen["contact_points"], axis=0), 0.12))

        result.files, result.plot_error = draw(out_dir / "posture.png", draw_posture)
        from ..viz.scene import add_view, grasp_scene

        add_view(result, out_dir, lambda doc: grasp_scene(doc, chain, faces, mesh, c.mu[chosen["contacts"]]))
    return write_result(result, out_dir)
