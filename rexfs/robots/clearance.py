"""The grasp pipeline's collision side (:mod:`rexfs.collision`): where the object is (on a table, in
one of its stable poses), the scene the robot must clear, the candidates a fingertip can touch, and
the guard that turns a posture of the reachability BMIs into a collision-free one with its proof.

Order of a grasp job (``[collision] enabled``, the default):

1. :func:`place_object`: the object's pose, as ``[pipeline]`` gives it or, with ``[scene]
   stable_pose``, resting on the table: trimesh's ``compute_stable_poses`` (most probable first),
   turned by ``yaw`` about the table normal and set down on the table top at ``object_position``
   (its component along the normal is replaced).
2. :func:`build_scene`: the object's convex pieces placed, the table, the obstacles.
3. :func:`touchable`: the candidates a fingertip can touch. A sphere tip of radius r touching
   ``x`` with outward normal ``n`` has its centre at ``x + r n`` whatever the posture, so a candidate
   is dropped when that sphere would dip below the table plus ``clearance``, or when the sphere
   shrunk by ``tip_depth`` would meet a piece (it would press into the object deeper than allowed in
   every posture). A face tip (no radius) needs its contact at ``clearance`` above the table.
4. :class:`CollisionGuard`: per posture found by the BMIs, the nearest collision-free posture
   (:func:`~rexfs.collision.repair.repair_posture`), its separating planes, their verification
   (:func:`~rexfs.collision.certificate.verify_planes`) and the independent check against the real
   mesh (:func:`~rexfs.collision.check.check_collisions`); any failure rejects the posture with its reason.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..collision import Rules, Scene, Table, convex_pieces, separating_planes, urdf_collision_shapes, verify_planes
from ..collision.shapes import Shape
from ..errors import InputError
from ..spatial import rpy_matrix

__all__ = ["place_object", "task_in_object_frame", "build_scene", "rules_of", "touchable", "CollisionGuard",
           "Prepared", "prepare"]


def _align(normal) -> np.ndarray:
    """A rotation taking +z to the unit ``normal``."""
    z = np.array([0.0, 0.0, 1.0])
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    v, c = np.cross(z, n), float(z @ n)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K * ((1 - c) / (v @ v))


_STABLE = {}  # mesh digest -> trimesh's stable poses (seconds per mesh; a process asks again and again)


def stable_poses(mesh) -> tuple[np.ndarray, np.ndarray]:
    """``(transforms, probabilities)``: trimesh's ``compute_stable_poses`` of ``mesh`` (deterministic),
    computed once per mesh content in a process (a run, its verification, a script's many runs)."""
    from ..collision.decompose import mesh_digest

    key = mesh_digest(mesh.vertices, mesh.faces)
    if key not in _STABLE:
        _STABLE[key] = tuple(np.asarray(a, float) for a in mesh.compute_stable_poses())
    transforms, probs = _STABLE[key]
    return transforms.copy(), probs.copy()


def place_object(job) -> tuple[np.ndarray, np.ndarray, dict]:
    """``(R, p, info)``: the object frame in the robot base frame (``x_world = R x + p``) and what
    placed it (the stable pose's index and probability, with a table)."""
    sc = job.scene
    if sc is None or sc.stable_pose is None:
        return job.rotation, job.position, {}
    mesh = job.problem.geometry.to_trimesh()
    transforms, probs = stable_poses(mesh)
    order = np.argsort(-np.asarray(probs), kind="stable")
    if sc.stable_pose >= len(order):
        raise InputError(f"scene.stable_pose: the object has {len(order)} stable poses (0 to {len(order) - 1})",
                         field="scene.stable_pose")
    T = transforms[order[sc.stable_pose]]
    R0, p0 = T[:3, :3], T[:3, 3]
    p0 = p0 - np.array([0.0, 0.0, (mesh.vertices @ R0.T + p0)[:, 2].min()])  # resting on z = 0
    n = np.asarray(sc.table_normal, float) / np.linalg.norm(sc.table_normal)
    A = _align(n) @ rpy_matrix(0.0, 0.0, np.radians(sc.yaw))
    base = job.position - (job.position @ n) * n + sc.table_height * n
    return A @ R0, A @ p0 + base, {"stable_pose": int(sc.stable_pose),
                                   "probability": float(probs[order[sc.stable_pose]]), "stable_poses": len(order)}


def _obstacle(o, base_dir) -> list[Shape]:
    R, p = rpy_matrix(*np.radians(o.rpy)), np.asarray(o.xyz, float)
    if (o.box is None) == (o.mesh is None):
        raise InputError("scene.obstacles: each obstacle is a box or a mesh", field="scene.obstacles")
    if o.box is not None:
        return [Shape("box", R, p, half=np.asarray(o.box, float) / 2)]
    from ..geometry.mesh import _load

    mesh = _load(base_dir / o.mesh, "scene.obstacles")
    mesh.apply_scale(o.scale)
    return [Shape("hull", np.eye(3), np.zeros(3), vertices=v).placed(R, p) for v in convex_pieces(mesh)]


def build_scene(job, R, p) -> tuple[Scene, dict]:
    """The :class:`~rexfs.collision.Scene` of ``job`` with the object at ``(R, p)``, and its summary."""
    import trimesh

    from ..collision.decompose import mesh_digest

    mesh = job.problem.geometry.to_trimesh()
    pieces = convex_pieces(mesh, job.collision.concavity)
    sc = job.scene
    table = None if sc.table_height is None else Table(np.asarray(sc.table_normal) / np.linalg.norm(sc.table_normal),
                                                       float(sc.table_height))
    obstacles = tuple(s for o in sc.obstacles for s in _obstacle(o, job.base_dir))
    world = trimesh.Trimesh(mesh.vertices @ R.T + p, mesh.faces, process=False)
    scene = Scene.from_pieces(pieces, R, p, table=table, obstacles=obstacles, mesh=world)
    return scene, {"pieces": len(pieces), "concavity": job.collision.concavity,
                   "mesh_sha256": mesh_digest(mesh.vertices, mesh.faces),
                   "table": None if table is None else table.to_dict(), "obstacles": len(obstacles)}


def rules_of(job) -> Rules:
    return Rules(job.collision.clearance, job.collision.tip_depth, tuple(f.link for f in job.faces),
                 job.collision.tip_body)


def touchable(faces, points, normals, scene: Scene, rules: Rules) -> tuple[np.ndarray, dict]:
    """``(keep, counts)``: the world candidates (``points``, outward ``normals``) some fingertip of
    ``faces`` can touch (module docstring, step 3); coal measures a tip sphere against the pieces."""
    import coal

    from ..collision.shapes import coal_geometry

    sizes = sorted({float(f.radius) if hasattr(f, "radius") else 0.0 for f in faces})
    pieces = [(coal_geometry(s), coal.Transform3s(s.R, s.p)) for s in scene.pieces]
    keep = np.zeros(len(points), bool)
    table_ok = np.zeros(len(points), bool)
    for r in sizes:  # a candidate stays when one tip size can touch it
        centres = points + r * normals
        ok = np.ones(len(points), bool)
        if scene.table is not None:
            ok &= centres @ scene.table.normal - r >= scene.table.height + rules.clearance
        table_ok |= ok
        if r > rules.tip_depth:
            ball = coal.Sphere(r - rules.tip_depth)
            for k in np.flatnonzero(ok):
                at = coal.Transform3s(np.eye(3), centres[k])
                ok[k] = all(coal.distance(ball, at, g, T, coal.DistanceRequest(), coal.DistanceResult()) > 0
                            for g, T in pieces)
        keep |= ok
    return keep, {"total": int(len(points)), "kept": int(keep.sum()), "below_table": int((~table_ok).sum()),
                  "tip_inside_object": int((table_ok & ~keep).sum())}


class CollisionGuard:
    """The collision side of one grasp job's scene: the pinocchio + coal model, built once,
    :meth:`hand_postures` for a floating hand's collision-free postures (with ``palm``) and
    :meth:`accept` for each whole-robot posture."""

    def __init__(self, chain, scene: Scene, rules: Rules, self_collision: bool = True, palm: str | None = None,
                 starts: int = 1):
        from ..collision.model import CollisionModel
        from .floating import FloatingHand

        self.chain, self.scene, self.rules, self.palm, self.starts = chain, scene, rules, palm, starts
        self.self_collision = self_collision
        self.model = CollisionModel(chain, scene, rules, self_collision=self_collision)
        self.shapes = urdf_collision_shapes(chain.urdf)
        self.floating = None if palm is None else FloatingHand(chain, palm, scene, rules, self_collision)

    def _inside(self, x, r) -> float:
        """How deep a ball of radius ``r`` (m) at ``x`` lies inside the object's pieces or below the
        table top (0: clear of both)."""
        import coal

        from ..collision.shapes import coal_geometry

        if not hasattr(self, "_pieces"):
            self._pieces = [(coal_geometry(s), coal.Transform3s(s.R, s.p)) for s in self.scene.pieces]
            balls = [s.ball() for s in self.scene.pieces]
            self._balls = (np.array([c for c, _ in balls]).reshape(-1, 3), np.array([b for _, b in balls]))
        x = np.asarray(x, float)
        centres, radii = self._balls
        near = np.flatnonzero(np.linalg.norm(centres - x, axis=1) - radii < r)  # the others are farther than r
        ball, at = coal.Sphere(float(r)), coal.Transform3s(np.eye(3), x)
        d = min((coal.distance(ball, at, *self._pieces[k], coal.DistanceRequest(), coal.DistanceResult())
                 for k in near), default=np.inf)
        table = self.scene.table
        if table is not None:
            d = min(d, float(x @ table.normal) - table.height - r)
        return max(0.0, -float(d))

    def hand_postures(self, contacts):
        """Collision-free postures of the hand alone touching ``contacts`` (:mod:`.floating`): per palm
        start (:func:`~.floating.palm_starts`, the best ``starts``) yields ``(pose, repair)``, ``pose``
        ``(R_palm, p_palm, finger joints)`` or None when the repair from that start found none."""
        from ..collision.repair import repair_posture
        from .floating import FLOAT_JOINTS, palm_starts

        points = np.array([c.point for c in contacts], float)
        centre = np.mean([s.vertices.mean(0) for s in self.scene.pieces], axis=0) if self.scene.mesh is None \
            else self.scene.mesh.centroid
        up = None if self.scene.table is None else self.scene.table.normal
        starts = palm_starts(self.chain, self.palm, [c.face for c in contacts], points, centre=centre, up=up,
                             inside=self._inside)
        for _, R, p, fingers in starts[:self.starts]:
            turn, angles = self.floating.angles(R, p, fingers)
            rep = repair_posture(self.floating.model(turn), contacts, angles)
            if rep.angles is None:
                yield None, rep
                continue
            Rb, pb = self.floating.palm_pose(turn, rep.angles)
            yield (Rb, pb, {n: v for n, v in rep.angles.items() if n not in FLOAT_JOINTS}), rep

    def accept(self, angles: dict, contacts) -> tuple[dict | None, dict]:
        """``(angles or None, block)``: the repaired posture (every actuated joint) or None, and the
        ``collision`` block (repair, certificate, its verification, the independent check, or the reason)."""
        from ..collision.check import check_collisions
        from ..collision.repair import repair_posture

        rep = repair_posture(self.model, contacts, angles)
        block = {"repair": rep.to_dict()}
        if rep.angles is None:
            return None, {**block, "reason": f"collision: {rep.message}"}
        full = {n: rep.angles.get(n, angles.get(n, 0.0)) for n in self.chain.actuated}
        for j in self.chain.joints:
            if j.mimic is not None:
                full[j.name] = self.chain.mimicked(j, full)
        planes = separating_planes(self.chain, self.shapes, full, self.scene, self.rules, self.self_collision)
        verified = verify_planes(self.chain, self.shapes, full, self.scene, self.rules, planes, self.self_collision)
        block.update(planes=planes, verified=verified)
        if not verified["ok"]:
            return None, {**block, "reason": f"collision certificate failed: {verified['message']}"}
        check = check_collisions(self.chain.urdf, full, self.scene, self.rules, self.chain)
        block["check"] = check
        if not check["ok"]:
            return None, {**block, "reason": f"collision check failed: {check['message']}"}
        return full, block


@dataclass(frozen=True)
class Prepared:
    """A grasp job made ready for its scene: the object's pose (``rotation``, ``position``), the
    ``problem`` on the touchable candidates (None when fewer than the fingers), ``kept`` (their indices among the job's candidates), the
    ``guard`` (None with collision avoidance off), the ``collision`` block of ``result.json`` and the
    BMIs' ``link_halfspaces`` (:func:`above_table`)."""

    rotation: np.ndarray
    position: np.ndarray
    problem: object
    kept: np.ndarray
    guard: CollisionGuard | None
    collision: dict
    link_halfspaces: tuple = ()


def task_in_object_frame(job, R):
    """The job's problem with its W_R turned from the world into the object frame (``[scene]
    task_frame = "world"``: ``f_o = R' f_w``, ``m_o = R' m_w``), else as it is."""
    if job.scene is None or job.scene.task_frame != "world":
        return job.problem
    W = job.problem.wrench_set
    V = np.asarray(W.vertices, float)
    turned = np.hstack([V[:, :3] @ R, V[:, 3:] @ R])  # rows: (R' f)' = f' R
    return replace(job.problem, wrench_set=replace(W, vertices=turned, description=f"{W.description} (given in the "
                                                   "world frame, turned into the object frame)"))


ARM_MARGIN = 0.05  # m: an arm link's origin above the table in the BMIs (a UR5 link's radius is about 4.5 cm)


def above_table(job, scene: Scene, rules: Rules) -> tuple:
    """The BMIs' half-spaces that keep link origins above the table: the hand's links (below the palm)
    by the smallest fingertip radius plus the clearance, the arm's by ``ARM_MARGIN``; the links mounted
    on the table are left alone. They steer the BMIs toward postures the repair can clear; no proof
    rests on them (the planes and the check judge the posture)."""
    from ..collision import mounted_links

    if scene.table is None:
        return ()
    chain, palm = job.chain, job.palm
    mounted = set(mounted_links(chain))
    hand = {link for link in chain.links if link == palm or palm in {j.parent for j in chain.path_to(link)}}
    radius = min((float(f.radius) for f in job.faces if hasattr(f, "radius")), default=0.0)
    n, h = scene.table.normal, scene.table.height
    return ((n, h + radius + rules.clearance, tuple(sorted(hand))),
            (n, h + ARM_MARGIN, tuple(sorted(set(chain.links) - hand - mounted))))


def prepare(job) -> Prepared:
    """Steps 1-3 of the module docstring for ``job`` (a :class:`~rexfs.config.grasp.GraspJob`)."""
    R, p, placed = place_object(job)
    problem = task_in_object_frame(job, R)
    c = problem.candidates
    every = np.arange(c.n)
    if job.collision is None or not job.collision.enabled:
        return Prepared(R, p, problem, every, None,
                        {"enabled": False, "placement": placed,
                         "message": "collision avoidance is off ([collision] enabled = false): links may enter "
                                    "the object, the table and each other"})
    if not hasattr(job.problem.geometry, "to_trimesh"):
        raise InputError("collision avoidance needs an object with a mesh or a primitive shape; set [collision] "
                         "enabled = false for candidates without one", field="collision.enabled")
    if not urdf_collision_shapes(job.chain.urdf):
        return Prepared(R, p, problem, every, None,
                        {"enabled": True, "placement": placed, "elements": 0,
                         "message": "the URDF has no collision geometry: nothing to check (links may enter the "
                                    "object and the table)"})
    from importlib.util import find_spec

    if find_spec("coacd") is None or find_spec("pinocchio") is None:
        raise InputError("collision avoidance needs pinocchio, coal and CoACD: pip install 'rexfs[robots]', or set "
                         "[collision] enabled = false", field="collision.enabled")
    scene, info = build_scene(job, R, p)
    rules = rules_of(job)
    keep, counts = touchable(job.faces, c.points @ R.T + p, c.normals @ R.T, scene, rules)
    kept = np.flatnonzero(keep)
    guard = CollisionGuard(job.chain, scene, rules, job.collision.self_collision, job.palm,
                           job.collision.hand_starts)
    block = {"enabled": True, "rules": rules.to_dict(), "self_collision": job.collision.self_collision,
             "self_excluded": [list(pair) for pair in guard.model.excluded], "scene": info, "placement": placed,
             "candidates": counts, "elements": len(guard.shapes),
             "message": ("every link clears the object's convex pieces, the table and the obstacles" if guard.shapes
                         else "the URDF has no collision geometry: nothing to check")}
    enough = len(kept) >= problem.fingers
    return Prepared(R, p, replace(problem, candidates=c.subset(kept)) if enough else None, kept, guard, block,
                    above_table(job, scene, rules))


def reach_balls(chain, palm: str, faces) -> list[tuple[np.ndarray, float]]:
    """For each fingertip, a ball ``(centre, radius)`` in the palm frame that holds every point it can
    touch over the joint ranges (sound for any limits: each revolute joint sweeps the ball about its
    axis, each prismatic joint along its stroke). A sphere tip touches within its radius of its
    centre; a face, within its vertices' ball."""
    by_child = {j.child: j for j in chain.joints}
    out = []
    for f in faces:
        V = np.atleast_2d(f.vertices)
        c = V.mean(axis=0)
        rho = float(f.radius) if hasattr(f, "radius") else float(np.linalg.norm(V - c, axis=1).max())
        link = f.link
        while link != palm:  # up the chain: the ball in the parent link's frame
            j = by_child[link]
            if j.kind == "prismatic":
                lo, hi = j.lower * j.axis, j.upper * j.axis
                c, rho = c + (lo + hi) / 2, rho + float(np.linalg.norm(hi - lo)) / 2
            elif j.kind == "revolute":
                a = j.axis / np.linalg.norm(j.axis)
                along = (c @ a) * a
                rho, c = rho + float(np.linalg.norm(c - along)), along
            c = j.origin_R @ c + j.origin_p
            link = j.parent
        out.append((c, rho))
    return out


def hand_compatible(points, balls, normals=None, radii=None, apart=None) -> bool:
    """Whether some assignment of the contact ``points`` (world) to the fingertips puts every pair
    within the largest distance their two reach balls allow (:func:`reach_balls`): a necessary
    condition for the hand to touch them all, whatever its palm pose and posture. With the contacts'
    outward ``normals``, the fingertips' sphere ``radii`` (0 for a face) and ``apart`` (which pairs of
    fingertips the collision model keeps apart, :func:`tips_kept_apart`), also that no two of those
    tip spheres overlap: a sphere of radius r touching ``x`` has its centre at ``x + r n`` in every
    posture."""
    import itertools

    x = np.asarray(points, float)
    dist = np.linalg.norm(x[:, None] - x[None], axis=2)
    C = np.array([c for c, _ in balls])
    R = np.array([r for _, r in balls])
    span = np.linalg.norm(C[:, None] - C[None], axis=2) + R[:, None] + R[None]
    m = len(x)
    spheres = normals is not None and radii is not None and apart is not None and np.any(apart)
    if spheres:
        r = np.asarray(radii, float)
        centres = x[:, None, :] + r[None, :, None] * np.asarray(normals, float)[:, None, :]  # contact, finger
    for perm in itertools.permutations(range(len(balls)), m):
        p = list(perm)
        if not np.all(dist <= span[np.ix_(p, p)] + 1e-12):
            continue
        if spheres:
            c = centres[np.arange(m), p]
            gap = np.linalg.norm(c[:, None] - c[None], axis=2) - r[p][:, None] - r[p][None]
            if np.any((gap < 0) & apart[np.ix_(p, p)]):
                continue
        return True
    return False


def tip_radii(faces) -> np.ndarray:
    """Each fingertip's sphere radius (m; 0 for a face tip)."""
    return np.array([float(f.radius) if hasattr(f, "radius") else 0.0 for f in faces])


def tips_kept_apart(chain, faces, excluded, self_collision: bool = True) -> np.ndarray:
    """``(F, F)`` booleans: whether the collision model keeps fingertips ``a`` and ``b`` apart --
    self-collision on, their links on different rigid bodies that no moving joint joins, and no pair
    of their elements among the ``excluded`` ones (element names, overlapping at the zero posture:
    :func:`rexfs.collision.certificate.self_pairs`). Pairs whose elements never meet in any posture
    count as kept: they cannot overlap either."""
    F = len(faces)
    out = np.zeros((F, F), bool)
    if not self_collision:
        return out
    body = chain.rigid_bodies()
    adjacent = {frozenset((body[j.parent], body[j.child])) for j in chain.joints if j.kind != "fixed"}
    excluded = {frozenset((a.split("#")[0], b.split("#")[0])) for a, b in excluded}
    for a in range(F):
        for b in range(F):
            la, lb = faces[a].link, faces[b].link
            out[a, b] = (a != b and body[la] != body[lb] and frozenset((body[la], body[lb])) not in adjacent
                         and frozenset((la, lb)) not in excluded)
    return out


def reach_test(chain, palm: str, faces, excluded=None, self_collision: bool = True):
    """``test(points, normals) -> bool``: the hand's reach test (:func:`hand_compatible`) of contacts
    at world ``points`` with outward ``normals``, the tip spheres kept apart as the collision model
    keeps them (``excluded``: its self-collision exclusions; None: collision avoidance off, no tip
    rule). The pipeline's and ``rexfs verify``'s one rule."""
    balls, radii = reach_balls(chain, palm, faces), tip_radii(faces)
    apart = None if excluded is None else tips_kept_apart(chain, faces, excluded, self_collision)

    def test(points, normals) -> bool:
        return hand_compatible(points, balls, normals, radii, apart)
    return test
