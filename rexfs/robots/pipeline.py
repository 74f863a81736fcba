"""``job = "grasp"``: the whole pipeline -- candidates -> certified search (top K) -> polish ->
reachability with an arm and a hand -> the best grasp the robot can make.

    job = "grasp"
    name = "cylinder"
    [object] / [sampling] / [task] / [grasp] / [search] / [refine]   # as for a search config
    [robot]
    urdf = "..."                      # default: the built-in IRB140 + 3-finger hand
    palm_link = "palm"
    [pipeline]
    object_position = [0.5, 0.0, 0.08]    # object frame origin in the robot base frame (m)
    object_rpy = [0.0, 0.0, 0.0]          # object frame orientation (deg, URDF roll-pitch-yaw)
    candidate_labels = [0]                # keep only these faces (e.g. the cylinder's side)
    top = 10                              # combinations checked, best first (default: search.top, else 10)
    palm_halfspaces = [[0, 0, 1, 0.2]]    # h' p_palm >= d (world): e.g. the palm above the object
    hand_attempts = 3                     # palm poses tried per finger assignment
    finger_links = ["finger_a_distal", ...]   # default: the built-in hand's faces

Reachability of one combination (a decomposition of eq. 18-21 into two BMIs, each solved by
Algorithm 1): (A) the hand alone with a floating palm, each fingertip face on its contact point with
the normals opposed (20-21), every assignment of contacts to fingers; (B) the arm to the palm pose
found by (A), position and orientation. (A) infeasible proves that no palm pose and finger posture
touches these contacts with that assignment; a failed (B) only rejects that palm pose, and (A) is
re-run with a new seed. The chosen answer is verified by forward kinematics of the full chain.

Past the run's deadline (or on SIGINT / SIGTERM) the job stops where it is -- in the search (its
anytime answer is the ``search`` block) or between reachability BMIs (the combinations rejected so
far stay) -- with status ``timeout`` / ``interrupted``.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .._version import __version__
from ..io import write_json_atomic

PIPE_KEYS = {"object_position", "object_rpy", "candidate_labels", "top", "palm_halfspaces", "hand_attempts",
             "finger_links", "max_iter", "restarts"}


@dataclass(frozen=True)
class GraspJob:
    """A validated ``job = "grasp"`` config: the search config and problem (candidates filtered),
    the robot, the object pose ``(position, rotation)``, ``top`` K, palm half-spaces ``(k, 4)``,
    hand attempts per assignment, the finger faces and the BMI options."""

    cfg: object
    problem: object
    chain: object
    palm: str
    urdf: Path
    position: np.ndarray
    rotation: np.ndarray
    top: int
    halfspaces: np.ndarray
    attempts: int
    faces: tuple
    ik_options: dict


def _rpy_deg(rpy):
    from ..spatial import rpy_matrix

    return rpy_matrix(*np.radians(np.asarray(rpy, float)))


def parse_grasp(doc: dict, source: str, base_dir: Path | None = None, name: str | None = None):
    """A validated :class:`GraspJob`; relative paths against ``base_dir`` (default: the folder of
    ``source``); ``name``: the default name (else the stem of ``source``)."""
    from ..config.search import _Reader, parse_config
    from ..errors import InputError
    from .models import builtin_faces
    from .reach_job import parse_robot

    top = _Reader(doc, "", source)
    search_doc = {k: v for k, v in doc.items() if k not in ("job", "robot", "pipeline")}
    base_dir = Path(source).parent if base_dir is None else Path(base_dir)
    cfg = parse_config(search_doc, source=source, base_dir=base_dir, name_default=name or Path(source).stem)
    if cfg.problem.dim != 3 or cfg.problem.contact.kind != "point":
        raise InputError("the grasp pipeline needs a 3D object and point contacts", source=source, field="grasp")
    chain, palm, path = parse_robot(doc, source, top, base_dir)
    r = _Reader(top.table("pipeline"), "pipeline", source)
    r.allow(PIPE_KEYS)
    pos = r.array("object_position", ndim=1, width=3, default=np.zeros(3))
    rpy = r.array("object_rpy", ndim=1, width=3, default=np.zeros(3))
    labels = r.t.get("candidate_labels")
    if labels is not None and (not isinstance(labels, list) or not all(isinstance(v, int) for v in labels)):
        raise r.err("candidate_labels", "must be a list of integer face labels")
    search_top = (doc.get("search") or {}).get("top")
    K = r.number("top", cfg.top if search_top is not None else 10, integer=True, positive=True)
    hs = r.array("palm_halfspaces", ndim=2, width=4, default=np.zeros((0, 4)))
    attempts = r.number("hand_attempts", 3, integer=True, positive=True)
    links = r.t.get("finger_links")
    faces = builtin_faces()
    if links is not None:
        if not isinstance(links, list) or not all(isinstance(v, str) for v in links):
            raise r.err("finger_links", "must be a list of link names")
        by = {f.link: f for f in faces}
        bad = [v for v in links if v not in by]
        if bad:
            raise r.err("finger_links", f"no contact face known for {bad} (faces: {', '.join(by)})")
        faces = tuple(by[v] for v in links)
    for f in faces:
        if f.link not in chain.links:
            raise r.err("finger_links", f"link {f.link!r} is not in {path}")
    if len(faces) != cfg.problem.fingers:
        raise InputError(f"{len(faces)} finger faces but grasp.fingers = {cfg.problem.fingers}", source=source,
                         field="grasp.fingers")
    problem = cfg.problem
    if labels is not None:
        c = problem.candidates
        keep = np.isin(c.labels, labels) if c.labels is not None else np.zeros(c.n, bool)
        if keep.sum() < problem.fingers:
            raise r.err("candidate_labels", f"keeps {int(keep.sum())} candidates, fewer than the fingers")
        from ..problem.candidates import Candidates

        problem = replace(problem, candidates=Candidates(c.points[keep], c.normals[keep], c.mu[keep],
                                                         c.labels[keep], source=c.source))
    opts = {"max_iter": r.number("max_iter", 20, integer=True, positive=True),
            "restarts": r.number("restarts", 4, integer=True, positive=True)}
    return GraspJob(cfg, problem, chain, palm, path, pos, _rpy_deg(rpy), K, hs, attempts, faces, opts)


def check_reachable(chain, palm, faces, points, normals, halfspaces=(), attempts: int = 3, seed: int = 0,
                    max_iter: int = 20, restarts: int = 4):
    """Try every assignment of the world ``points`` / outward ``normals`` to ``faces``; returns
    ``(answer or None, tries)``: ``answer`` has ``joint_angles`` (all actuated joints), ``assignment``
    (face index per contact), ``palm_position``, ``palm_rotation``; ``tries`` lists each attempt."""
    from .ik import REACHABLE, UNREACHABLE, Contact, IKProblem

    tries = []
    hs = [(h[:3], h[3]) for h in np.asarray(halfspaces, float).reshape(-1, 4)]
    arm = IKProblem(chain, palm, orientation=True)
    for perm in itertools.permutations(range(len(faces))):
        contacts = [Contact(faces[perm[i]], points[i], normals[i]) for i in range(len(points))]
        hand = IKProblem(chain, None, contacts, hs, base_link=palm)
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
                if j.kind == "revolute":
                    angles[j.name] = rb.joint_angles[j.name]
            ok, perr, nerr, why = IKProblem(chain, None, contacts).verify(angles)  # full chain from the root
            palm_pose = chain.fk(angles)[palm]
            if not ok or any(h @ palm_pose[1] < d - 1e-7 for h, d in hs):
                t["reason"] = f"full-chain check failed: {why or 'palm half-space violated'}"
                continue
            return {"joint_angles": angles, "assignment": list(perm), "palm_position": palm_pose[1].tolist(),
                    "palm_rotation": palm_pose[0].tolist(), "position_error": perr, "normal_error": nerr}, tries
    return None, tries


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


def run_grasp(doc: dict, source: str, out_dir: Path, name: str, extra: dict | None = None, progress=None,
              deadline: float | None = None) -> dict:
    """Parse ``doc`` (:func:`parse_grasp`) and run it (:func:`run_parsed`)."""
    return run_parsed(parse_grasp(doc, source), doc, source, out_dir, name, extra=extra, progress=progress,
                      deadline=deadline)


def run_parsed(job: GraspJob, doc: dict, source: str, out_dir: Path, name: str, extra: dict | None = None,
               progress=None, deadline: float | None = None) -> dict:
    """The pipeline (module docstring) of ``job`` (:func:`parse_grasp` of ``doc``); ``deadline``
    (``time.monotonic()``, or the enclosing ``time_limit`` scope's) stops it in the search or
    between reachability BMIs."""
    from ..refine.polish import polish
    from ..search import solve
    from ..search.progress import SearchStopped, time_limit
    from ..solvers.status import INTERRUPTED, TIMEOUT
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
    chosen, rejected = None, []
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
        if ans is None:
            item["reason"] = _reason(tries, len(faces))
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
    status = "reachable" if chosen else ("infeasible" if res.status == "infeasible" else "none_reachable")
    if stopped and not chosen:
        status = stopped
    search = {"status": res.status, "rho": res.rho, "top": top, "time": t_search}
    if stopped and res.status == stopped:  # the search's anytime answer
        search.update(contacts=list(res.contacts), lower_bound=res.extra["lower_bound"], gap=res.extra["gap"])
    out = {"rexfs_version": __version__, "name": name, "job": "grasp", **(extra or {}), "status": status,
           "rho": chosen["rho"] if chosen else None, "urdf": urdf, "palm_link": palm, "search": search,
           "chosen": chosen, "rejected": rejected,
           "object_pose": {"position": pos.tolist(), "rotation": R_o.tolist()},
           "message": (f"rank {chosen['rank']} reachable, rho = {chosen['rho']:.4g}" if chosen else
                       f"{stopped} after {len(rejected)} combinations rejected" if stopped else
                       f"none of the top {len(top)} combinations is reachable"),
           "config": {"path": source, "document": doc}, "timings": {"wall": time.perf_counter() - t0}}
    out_dir.mkdir(parents=True, exist_ok=True)
    if cfg.plot and chosen:
        try:
            import trimesh

            from ..viz.robot import plot_posture

            geo = problem.geometry
            mesh = geo.to_trimesh() if hasattr(geo, "to_trimesh") else None
            if mesh is not None:
                mesh = trimesh.Trimesh(mesh.vertices @ R_o.T + pos, mesh.faces, process=False)
            plot_posture(out_dir / "posture.png", chain, [(chosen["joint_angles"], f"rank {chosen['rank']}", "0.2")],
                         faces=faces, mesh=mesh, contacts=np.array(chosen["contact_points"]),
                         title=f"{name}: rho = {chosen['rho']:.4g}",
                         zoom=(np.mean(chosen["contact_points"], axis=0), 0.12))
            out["files"] = {"plot": "posture.png"}
        except Exception as exc:  # a plot never loses a result
            out["plot_error"] = str(exc)
    write_json_atomic(out_dir / "result.json", out)
    return out
