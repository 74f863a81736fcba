"""``rexfs verify`` on a grasp folder: the chosen posture's collision certificate, re-derived.

From the config the run recorded (``result.json``'s ``config``, or the user's own), it rebuilds the
robot (the composed URDF), the object's pose (:func:`~.clearance.place_object`), its convex pieces
from the mesh (:func:`rexfs.collision.convex_pieces`), the table and obstacles, and the rules
(clearance, tip depth, fingertips). Then, with our own forward kinematics and the URDF's collision
elements read by :func:`rexfs.collision.urdf_collision_shapes`, it checks that

* every fingertip touches its contact (to the IK's tolerance) and every joint is within its limits;
* every contact is one of the run's candidates that a fingertip can touch, at the recorded pose;
* every separating plane of ``chosen.collision.planes`` separates its pair, every close pair has
  one (the links' pairs among them, unless ``[collision] self_collision = false``), every link
  clears the table (:func:`rexfs.collision.verify_planes`);
* what ``result.json`` says about the scene (object pose, rules, pieces) is what was rebuilt;
* the search block's claims (:func:`_ranking`): every combination of ``search.top`` -- the K the
  hand was asked about, "the best the hand can make" -- has contacts a fingertip can touch, passes
  the hand's reach test re-derived from the URDF (:func:`~.clearance.reach_test`) and costs the rho
  it says (Subproblem 1 solved again), in order of rho for the ranking; the chosen combination is
  one of them, or says it is the fallback's and passes the same tests.

It trusts no solver output: the planes are data, checked by support functions.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["verify_grasp"]


def verify_grasp(result: dict, config: dict, source: str) -> list[str]:
    """The problems found in a grasp ``result`` (its ``result.json``) rebuilt from the config document
    ``config`` read from ``source`` (its relative paths against ``source``'s folder); [] when it verifies."""
    from ..collision import urdf_collision_shapes, verify_planes
    from ..config.grasp import parse_grasp
    from .clearance import build_scene, place_object, rules_of
    from .ik import Contact, IKProblem

    chosen = result.get("chosen")
    if not isinstance(chosen, dict):
        return [f"result.json: status {result.get('status')!r}: no chosen grasp to verify"]
    job = parse_grasp(config, source)
    if job.collision is None or not job.collision.enabled:
        return ["collision avoidance was off for this run ([collision] enabled = false): no certificate to verify"]
    R, p, _ = place_object(job)
    problems = []
    pose = result.get("object_pose") or {}
    if not (np.allclose(pose.get("rotation"), R, atol=1e-9) and np.allclose(pose.get("position"), p, atol=1e-9)):
        problems.append("result.json: object_pose: not the pose the config places the object in")
    scene, info = build_scene(job, R, p)
    rules = rules_of(job)
    block = result.get("collision") or {}
    if block.get("rules") != rules.to_dict():
        problems.append(f"result.json: collision.rules: {block.get('rules')} differ from the config's {rules.to_dict()}")
    if (block.get("scene") or {}).get("pieces") != info["pieces"]:
        problems.append(f"result.json: collision.scene.pieces: {block.get('scene', {}).get('pieces')} recorded, "
                        f"{info['pieces']} rebuilt")
    angles = chosen.get("joint_angles")
    if not isinstance(angles, dict):
        return problems + ["result.json: chosen.joint_angles: missing"]
    try:
        angles = {str(k): float(v) for k, v in angles.items()}
    except (TypeError, ValueError):
        return problems + ["result.json: chosen.joint_angles: not numbers"]
    chain = job.chain
    if set(angles) != set(chain.actuated):
        return problems + [f"result.json: chosen.joint_angles: not the robot's joints {list(chain.actuated)}"]
    if not chain.within_limits(angles, tol=1e-7):
        problems.append("result.json: chosen.joint_angles: a joint outside its limits (or a mimic off its source)")
    c = job.problem.candidates
    world_p, world_n = c.points @ R.T + p, c.normals @ R.T
    contacts = []
    try:
        assignment = [int(k) for k in chosen["assignment"]]
        points = np.asarray(chosen["contact_points"], float)
        normals = np.asarray(chosen["contact_normals"], float)
        index = [int(i) for i in chosen["contacts"]]
    except (KeyError, TypeError, ValueError):
        return problems + ["result.json: chosen: needs assignment, contacts, contact_points and contact_normals"]
    polished = chosen.get("polished") is not None
    for k, (i, x, n) in enumerate(zip(index, points, normals)):
        if not 0 <= i < c.n:
            problems.append(f"result.json: chosen.contacts[{k}]: no candidate {i}")
            continue
        if not polished and (np.abs(world_p[i] - x).max() > 1e-9 or np.abs(world_n[i] - n).max() > 1e-9):
            problems.append(f"result.json: chosen.contact_points[{k}]: not candidate {i} at the object's pose")
        contacts.append(Contact(job.faces[assignment[k]], x, n))
    ok, perr, nerr, why = IKProblem(chain, None, contacts).verify(angles)
    if not ok:
        problems.append(f"the fingertips are off their contacts: {why}")
    try:
        shapes = urdf_collision_shapes(chain.urdf)
    except InputError as e:
        return problems + [f"cannot read the robot's collision geometry: {e}"]
    rep = verify_planes(chain, shapes, angles, scene, rules, (chosen.get("collision") or {}).get("planes"),
                        job.collision.self_collision)
    if not rep["ok"]:
        problems.append(f"collision certificate: {rep['message']}")
    return problems + _ranking(job, result, R, p, scene, rules, shapes)


def _ranking(job, result: dict, R, p, scene, rules, shapes) -> list[str]:
    """The problems with the search block's claims (module docstring), re-derived from the config,
    the URDF and the scene."""
    from ..collision.certificate import self_pairs
    from ..search.common import evaluate
    from .clearance import reach_test, task_in_object_frame, touchable

    search, chosen = result.get("search") or {}, result["chosen"]
    problem = task_in_object_frame(job, R)
    c = problem.candidates
    world_p, world_n = c.points @ R.T + p, c.normals @ R.T
    try:
        top = [([int(i) for i in e["contacts"]], float(e["rho"])) for e in search["top"]]
        picked = [int(i) for i in chosen["contacts"]]
    except (KeyError, TypeError, ValueError):
        return ["result.json: search.top: each entry needs its contacts and rho"]
    keep, _ = touchable(job.faces, world_p, world_n, scene, rules)
    own = job.collision.self_collision
    test = reach_test(job.chain, job.palm, job.faces, self_pairs(job.chain, shapes)[1] if own else (), own)
    problems = []

    def claim(where: str, idx: list, rho: float | None) -> None:
        if len(idx) != problem.fingers or len(set(idx)) != len(idx) or not all(0 <= i < c.n for i in idx):
            problems.append(f"result.json: {where}: not {problem.fingers} distinct candidates")
        elif not keep[idx].all():
            problems.append(f"result.json: {where}: a contact no fingertip can touch at the object's pose")
        elif not test(world_p[idx], world_n[idx]):
            problems.append(f"result.json: {where}: fails the hand's reach test re-derived from the URDF")
        elif rho is not None and not np.isclose(evaluate(problem, tuple(sorted(idx)), total=False).rho, rho,
                                                rtol=1e-6, atol=1e-9):
            problems.append(f"result.json: {where}: rho {rho:.6g} is not what Subproblem 1 gives")

    for k, (idx, rho) in enumerate(top):
        claim(f"search.top[{k}]", idx, rho)
    if search.get("hand_compatible") != len(top):
        problems.append(f"result.json: search.hand_compatible: {search.get('hand_compatible')} for {len(top)} "
                        "combinations in search.top")
    rhos = [rho for _, rho in top]
    slack = max(float(job.cfg.tol), 1e-9)  # the search ranks to its tolerance
    if search.get("order") == "rank" and any(b < a * (1 - slack) for a, b in zip(rhos, rhos[1:])):
        problems.append("result.json: search.top: the ranking's combinations are not in order of rho")
    if chosen.get("fallback"):
        claim("chosen.contacts (the fallback's)", picked, None)
    elif sorted(picked) not in [sorted(idx) for idx, _ in top]:
        problems.append("result.json: chosen.contacts: not one of search.top, and not the fallback's")
    return problems


def verify_grasp_dir(path, *, config=None):
    """A :class:`rexfs.search.verify.Report` for the grasp folder ``path``: its ``result.json`` against
    the run rebuilt from the folder's ``config.toml`` (or the user's own ``config``)."""
    from pathlib import Path

    from ..config.common import read_toml
    from ..io import read_json
    from ..problem.resolved import CONFIG
    from ..search.verify import Report

    path, rep = Path(path), Report()
    try:
        result = read_json(path / "result.json")
        source = Path(config) if config is not None else path / CONFIG
        doc = read_toml(source)
    except InputError as e:
        rep.bad_input = str(e)
        return rep.fail(rep.bad_input)
    if not isinstance(result, dict) or result.get("job") != "grasp":
        return rep.fail("result.json: job: not a grasp result")
    if result.get("chosen") is None:
        rep.not_applicable = f"result.json: status {result.get('status')!r}: no chosen grasp, so no certificate"
        return rep.fail(rep.not_applicable)
    if config is None and doc != (result.get("config") or {}).get("document"):
        from ..config.common import resolve_paths

        echo = (result.get("config") or {}).get("document")
        where = Path((result.get("config") or {}).get("path", ".")).parent
        if not isinstance(echo, dict) or resolve_paths(echo, where) != doc:
            return rep.fail(f"result.json: config.document: not the config of the folder's {CONFIG}")
    try:
        problems = verify_grasp(result, doc, str(source))
    except InputError as e:
        return rep.fail(f"cannot rebuild the run: {e}")
    for p in problems:
        rep.fail(p)
    if not problems:
        planes = (result["chosen"].get("collision") or {}).get("planes") or []
        rep.checked = {"planes": len(planes), "job": "grasp",
                       "self_collision": bool((doc.get("collision") or {}).get("self_collision", True))}
    return rep
