"""The whole hand in MuJoCo under the force-closure protocol of the dexterous-grasp benchmark
(DexGraspBench, from the BODex paper, ICRA 2025; our own implementation of its published protocol):
``rexfs simulate DIR --protocol fc`` on a robot grasp folder; the same hand and control under the
task's own W_R (:func:`wrench_test`: ``rexfs simulate DIR``, the default on a robot grasp folder) and
lifting the object off its table (:func:`tabletop_test`, ``--protocol tabletop``).

* **the hand**: the palm link and its subtree of the composed URDF (MuJoCo's URDF compiler, visual
  elements dropped, :func:`~.hand.hand_urdf`), the palm fixed at the found pose (the benchmark holds
  it by a mocap body; fixed is the stiff limit of that hold). **Every** link's collision geometry
  collides with the object (not with the other links); the URDF's masses and limits are kept, its
  joint friction dropped, each joint damped by ``damping``.
* **control**: a position actuator per hand joint (a mimic joint follows its source by an equality
  as stiff as the time step allows: one motor drives both, as the squeeze posture assumes) with
  stiffness ``kp`` (N m / rad; ``kp_slide``, N / m, for a prismatic one), its target
  moved from the pregrasp to the grasp posture in ``approach`` s, then to the squeeze posture in as
  long (:mod:`rexfs.robots.squeeze`: ``q_squeeze = q_grasp + K^-1 J' f``). Nothing else pushes: no
  constraint holds a contact, no force is injected at one.
* **the object**: a free body of ``mass`` kg (its inertia the mesh's, scaled), its geometry the convex
  pieces of the collision model (:mod:`rexfs.collision.decompose`), friction ``friction`` (tangential,
  torsional), no gravity.
* **the test**: after the squeeze settles, a force of ``accel`` x ``mass`` pushes the object's centre of
  mass along -x, +x, -y, +y, -z, +z in turn (world frame), each from the settled state, for ``hold``
  s. A direction holds when the object moves less than ``max_move`` m and turns less than
  ``max_turn`` deg, and has stopped creeping: its speed over the last ``creep_window`` s below
  ``max_creep`` m/s. The grasp succeeds when all six hold.
* **the wrench test** (:func:`wrench_test`): as the test above, but each push is a vertex of the
  task's W_R (its force and its moment, moved to the object's centre of mass); the grasp succeeds
  when every vertex holds. The hand presses only with its springs: ``kp`` times how far each target
  lies beyond where its joint stops (the squeeze of :mod:`rexfs.robots.squeeze`, less what the
  fingers sink into MuJoCo's soft contacts); no force of the plan is injected.
* **the solver**: elliptic cones, ``impratio`` and ``noslip`` as :class:`rexfs.physics.Settings` (a soft
  contact otherwise creeps under a tangential load its friction holds).
* **at the door**: a grasp posture whose hand starts deeper than ``max_start_penetration`` m inside the
  object's pieces (MuJoCo's contact distances at the grasp posture) fails before anything moves.

Every parameter is a field of :class:`Protocol`, with the benchmark's value by default where it
publishes one (kp 5, 10 m/s^2, 2 s holds, 5 cm, 15 deg, 100 g, friction 0.6 / 0.02, 1 cm).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InputError

__all__ = ["Protocol", "DIRECTIONS", "fc_test", "wrench_test", "tabletop_test", "run_protocol"]

DIRECTIONS = (("-x", (-1, 0, 0)), ("+x", (1, 0, 0)), ("-y", (0, -1, 0)), ("+y", (0, 1, 0)), ("-z", (0, 0, -1)),
              ("+z", (0, 0, 1)))
FILE = "benchmark.json"


@dataclass(frozen=True)
class Protocol:
    """The force-closure protocol's parameters (module docstring); units N, m, s, kg, deg."""

    kp: float = 5.0
    kp_slide: float = 1000.0
    kp_lift: float = 20000.0   # N / m: the palm's lift (tabletop)
    hand_mass: float = 1.0     # kg: the lift's damping is critical for this mass
    gravity: float = 9.81      # m/s^2 (tabletop)
    lift: float = 0.1          # m (tabletop)
    lift_time: float = 1.0     # s (tabletop): the lift's ramp, then as long held
    damping: float = 0.1
    accel: float = 10.0
    hold: float = 2.0
    max_move: float = 0.05
    max_turn: float = 15.0
    mass: float = 0.1
    friction: tuple = (0.6, 0.02)
    max_start_penetration: float = 0.01
    approach: float = 0.25
    settle: float = 0.5
    timestep: float = 0.001
    creep_window: float = 0.5
    max_creep: float = 0.005
    impratio: float = 100.0   # MuJoCo's: frictional vs normal constraint stiffness (rexfs.physics.Settings')
    noslip: int = 50          # MuJoCo's post-processing iterations that remove the soft contacts' residual slip


def _position_actuator(spec, name: str, joint: str, kp: float) -> None:
    """A position actuator on ``joint``: force ``kp (target - q)``."""
    import mujoco

    a = spec.add_actuator()
    a.name, a.target, a.trntype = name, joint, mujoco.mjtTrn.mjTRN_JOINT
    a.gainprm[0], a.biastype = kp, mujoco.mjtBias.mjBIAS_AFFINE
    a.biasprm[:3] = [0.0, -kp, 0.0]


def _hand_spec(urdf: str, palm: str, R, p, protocol: Protocol):
    import mujoco

    from ..spatial import quat_from_matrix
    from .hand import hand_urdf

    try:
        spec = mujoco.MjSpec.from_string(hand_urdf(urdf, palm))
    except ValueError as e:
        raise InputError(f"MuJoCo cannot read the hand: {str(e).splitlines()[0]}", source=urdf) from None
    root = spec.body(palm) or spec.worldbody.first_body()
    root.pos, root.quat = np.asarray(p, float), quat_from_matrix(np.asarray(R, float))
    mu, torsional = protocol.friction
    for b in spec.bodies[1:]:
        for g in b.geoms:
            g.contype, g.conaffinity, g.condim = 2, 1, 4
            g.friction = [mu, torsional, 1e-4]
        for j in b.joints:
            j.damping, j.frictionloss, j.armature = [protocol.damping, 0.0, 0.0], 0.0, 1e-3
    return spec


def _add_object(spec, pieces, mesh, protocol: Protocol):
    """The object as a free body at its mesh's centre of mass (world frame), one convex mesh geom per piece."""
    import mujoco

    com = np.asarray(mesh.center_mass, float)
    body = spec.worldbody.add_body()
    body.name, body.pos = "object", com
    body.add_freejoint()
    inertia = np.asarray(mesh.moment_inertia, float) * (protocol.mass / max(float(mesh.mass), 1e-12))
    body.explicitinertial, body.mass, body.ipos = True, protocol.mass, np.zeros(3)
    body.fullinertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    mu, torsional = protocol.friction
    for k, piece in enumerate(pieces):
        m = spec.add_mesh()
        m.name, m.uservert = f"piece{k}", (piece.world_vertices() - com).ravel().tolist()
        g = body.add_geom()
        g.type, g.meshname, g.contype, g.conaffinity, g.condim = mujoco.mjtGeom.mjGEOM_MESH, m.name, 1, 2, 4
        g.friction, g.density = [mu, torsional, 1e-4], 0.0


def _turned(q0, q1) -> float:
    """The angle (deg) between two unit quaternions (w first)."""
    return float(np.degrees(2 * np.arccos(np.clip(abs(np.dot(q0, q1)), 0.0, 1.0))))


class _Scene:
    """The MuJoCo scene of one protocol run (module docstring): the hand, the object, optionally the
    table with the palm on a lift (a slide along the table's normal, ``lift`` its actuator)."""

    def __init__(self, urdf, palm, palm_pose, postures, pieces, mesh, protocol: Protocol, table=None):
        import mujoco

        from ..robots.chain import load_urdf

        chain = load_urdf(urdf)
        spec = _hand_spec(urdf, palm, *palm_pose, protocol)
        hand = [j for b in spec.bodies[1:] for j in b.joints if j.name in postures["grasp"]]  # mimics included
        every = [j.name for j in hand]
        mimics = {j.name: j.mimic for j in chain.joints if j.mimic is not None and j.name in every}
        self.joints = [n for n in every if n not in mimics]  # the actuated ones
        slides = {j.name for j in hand if j.type == mujoco.mjtJoint.mjJNT_SLIDE}
        for name in self.joints:
            _position_actuator(spec, f"kp/{name}", name, protocol.kp_slide if name in slides else protocol.kp)
        for name, (source, multiplier, offset) in mimics.items():  # a mimic follows its source: one motor
            e = spec.add_equality()
            e.type, e.name1, e.name2 = mujoco.mjtEq.mjEQ_JOINT, name, source
            e.data[:5] = [offset, multiplier, 0.0, 0.0, 0.0]
            # MuJoCo's default (0.02 s) lets a light finger lag its source by millimetres, which
            # unloads the one motor's spring (the Panda's fingers: half the squeeze's force)
            e.solref = [2 * protocol.timestep, 1.0]
        _add_object(spec, pieces, mesh, protocol)
        spec.option.gravity = [0.0, 0.0, 0.0]
        if table is not None:
            n = np.asarray(table.normal, float)
            spec.option.gravity = (-protocol.gravity * n).tolist()
            plane = spec.worldbody.add_geom()
            plane.type, plane.size, plane.pos = mujoco.mjtGeom.mjGEOM_PLANE, [2.0, 2.0, 0.01], n * table.height
            plane.quat = _quat_z_to(n)
            plane.contype = plane.conaffinity = 3
            plane.condim, plane.friction = 4, [protocol.friction[0], protocol.friction[1], 1e-4]
            root = spec.body(palm) or spec.worldbody.first_body()
            lift = root.add_joint()
            lift.name, lift.type, lift.axis = "lift", mujoco.mjtJoint.mjJNT_SLIDE, (root_axis(root, n))
            lift.damping = [2 * np.sqrt(protocol.kp_lift * protocol.hand_mass), 0.0, 0.0]
            _position_actuator(spec, "lift", "lift", protocol.kp_lift)
            for b in spec.bodies[1:]:
                if b.name != "object":
                    b.gravcomp = 1.0  # the hand carries its own weight: the lift moves it, gravity loads the object
        spec.option.timestep = protocol.timestep
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio, spec.option.noslip_iterations = protocol.impratio, protocol.noslip
        try:
            self.model = model = spec.compile()
        except ValueError as e:
            raise InputError(f"MuJoCo cannot compile the benchmark scene: {str(e).splitlines()[0]}",
                             source=urdf) from None
        self.data = mujoco.MjData(model)
        self.qadr = [model.jnt_qposadr[model.joint(n).id] for n in every]
        self.grasp = np.array([postures["grasp"][n] for n in every])
        self.squeeze = np.array([postures["squeeze"][n] for n in every])
        pre = postures.get("pregrasp")
        self.pregrasp_used = pre is not None
        self.pregrasp = self.grasp if pre is None else np.array([pre[n] for n in every])
        self.actuated = np.array([n not in mimics for n in every])
        self.obj = model.body("object").id
        self.hand_geoms = model.geom_contype == 2
        self.lifted = table is not None
        self.protocol = protocol

    def start_penetration(self) -> float:
        """How deep the hand starts inside the object at the grasp posture (MuJoCo's contact distances)."""
        import mujoco

        m, d = self.model, self.data
        d.qpos[self.qadr] = self.grasp
        mujoco.mj_forward(m, d)
        depth = 0.0
        for c in d.contact[:d.ncon]:
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if (self.hand_geoms[c.geom1] and b2 == self.obj) or (self.hand_geoms[c.geom2] and b1 == self.obj):
                depth = max(depth, -float(c.dist))
        return depth

    def close(self, lift: float = 0.0) -> None:
        """From the pregrasp, the targets moved to the grasp, then to the squeeze, then settled."""
        import mujoco

        m, d, pr = self.model, self.data, self.protocol
        mujoco.mj_resetData(m, d)
        d.qpos[self.qadr] = self.pregrasp
        mujoco.mj_forward(m, d)
        steps = int(round(pr.approach / pr.timestep))
        for target_from, target_to in ((self.pregrasp, self.grasp), (self.grasp, self.squeeze)):
            for k in range(steps):
                self.set_targets(target_from + (target_to - target_from) * (k + 1) / steps, lift)
                mujoco.mj_step(m, d)
        for _ in range(int(round(pr.settle / pr.timestep))):
            mujoco.mj_step(m, d)

    def set_targets(self, q, lift: float = 0.0) -> None:
        n = int(self.actuated.sum())
        self.data.ctrl[:n] = np.asarray(q)[self.actuated]
        if self.lifted:
            self.data.ctrl[n] = lift


def root_axis(root, n) -> list:
    """The table normal ``n`` (world) in the hand root body's frame (its slide joint's axis)."""
    from ..spatial import quat_rotation

    return (quat_rotation(np.asarray(root.quat, float)).T @ np.asarray(n, float)).tolist()


def _quat_z_to(n) -> list:
    """A quaternion (w first) turning +z onto the unit ``n``."""
    from ..spatial import quat_from_matrix, tangent_frame

    u, v = tangent_frame(np.asarray(n, float))
    R = np.column_stack([u, v, n]) if np.linalg.det(np.column_stack([u, v, n])) > 0 else np.column_stack([v, u, n])
    return [float(x) for x in quat_from_matrix(R)]


def _door(name: str, scene: _Scene) -> tuple[dict, dict | None]:
    """``(base, refused)``: the block's common part for protocol ``name`` and, when the hand starts
    deeper than ``max_start_penetration`` inside the object, the block that fails it at the door (else None)."""
    base = {"protocol": name, "parameters": asdict(scene.protocol), "pregrasp_used": scene.pregrasp_used,
            "joints": scene.joints}
    depth = scene.start_penetration()
    base["start_penetration"] = depth
    if depth > scene.protocol.max_start_penetration:
        return base, {**base, "success": False, "directions": [],
                      "message": f"the hand starts {depth * 1e3:.1f} mm inside the object (at most "
                                 f"{scene.protocol.max_start_penetration * 1e3:g} mm): failed at the door"}
    return base, None


def _settled(scene: _Scene) -> np.ndarray:
    """The hand closed onto the object (:meth:`_Scene.close`): MuJoCo's integration state then."""
    import mujoco

    scene.close()
    state = np.empty(mujoco.mj_stateSize(scene.model, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(scene.model, scene.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    return state


def _pushes(scene: _Scene, state: np.ndarray, pushes) -> list[dict]:
    """Each ``(name, wrench)`` -- world frame: force (N) and moment (N m) about the object's centre of
    mass -- applied from the settled ``state`` for ``hold`` s: ``held`` (moved less than ``max_move``,
    turned less than ``max_turn``, stopped creeping), ``moved`` (m), ``turned`` (deg), ``creep`` (m/s)."""
    import mujoco

    model, data, obj, pr = scene.model, scene.data, scene.obj, scene.protocol
    mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    mujoco.mj_forward(model, data)
    p0, q0 = data.xpos[obj].copy(), data.xquat[obj].copy()
    hold_steps = int(round(pr.hold / pr.timestep))
    window = max(1, int(round(pr.creep_window / pr.timestep)))
    out = []
    for name, w in pushes:
        mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(model, data)
        moved = turned = 0.0
        trail = []
        for k in range(hold_steps):
            data.xfrc_applied[obj] = w
            mujoco.mj_step(model, data)
            moved = max(moved, float(np.linalg.norm(data.xpos[obj] - p0)))
            turned = max(turned, _turned(q0, data.xquat[obj]))
            if k >= hold_steps - window - 1:
                trail.append(data.xpos[obj].copy())
            if moved > 5 * pr.max_move:  # thrown: no need to watch it fly
                break
        creep = float(np.linalg.norm(trail[-1] - trail[0]) / pr.creep_window) if len(trail) > window else None
        held = moved < pr.max_move and turned < pr.max_turn and creep is not None and creep < pr.max_creep
        out.append({"direction": name, "held": bool(held), "moved": moved, "turned": turned, "creep": creep})
    return out


def fc_test(urdf: str, palm: str, palm_pose, postures: dict, pieces, mesh, protocol: Protocol = Protocol()) -> dict:
    """The protocol of the module docstring for the hand of ``urdf`` below ``palm`` at ``palm_pose``
    ``(R, p)`` (world), with ``postures`` (:func:`rexfs.robots.squeeze.squeeze_postures`), the object's
    convex ``pieces`` (world) and its real ``mesh`` (world; its mass properties): the block
    ``benchmark.json`` holds."""
    scene = _Scene(urdf, palm, palm_pose, postures, pieces, mesh, protocol)
    base, refused = _door("fc", scene)
    if refused is not None:
        return refused
    force = protocol.accel * protocol.mass
    out = _pushes(scene, _settled(scene), [(name, np.r_[force * np.asarray(d, float), np.zeros(3)])
                                           for name, d in DIRECTIONS])
    failed = [o["direction"] for o in out if not o["held"]]
    return {**base, "success": not failed, "directions": out,
            "message": "held in all six directions" if not failed else f"lost along {', '.join(failed)}"}


def wrench_test(urdf: str, palm: str, palm_pose, postures: dict, pieces, mesh, wrenches,
                protocol: Protocol = Protocol()) -> dict:
    """The task's own test with the whole hand: as :func:`fc_test`, but the pushes are the W_R vertices
    ``wrenches`` (a :class:`~rexfs.problem.wrench_set.WrenchSet` in the world frame), each applied
    for ``hold`` s from the settled grasp as a force and a moment about the object's centre of mass;
    ``directions`` named ``w0``, ``w1``, ... in W_R's order. The grasp holds when every vertex does."""
    scene = _Scene(urdf, palm, palm_pose, postures, pieces, mesh, protocol)
    base, refused = _door("wrench", scene)
    if refused is not None:
        return refused
    at_com = wrenches.with_origin(np.asarray(mesh.center_mass, float)).vertices
    out = _pushes(scene, _settled(scene), [(f"w{k}", w) for k, w in enumerate(at_com)])
    failed = [o["direction"] for o in out if not o["held"]]
    return {**base, "success": not failed, "directions": out,
            "message": f"held at all {len(out)} W_R vertices" if not failed else
                       f"lost at {len(failed)} of {len(out)} W_R vertices ({', '.join(failed)})"}


def tabletop_test(urdf: str, palm: str, palm_pose, postures: dict, pieces, mesh, table,
                  protocol: Protocol = Protocol()) -> dict:
    """The tabletop protocol: the object resting on ``table`` (a :class:`rexfs.collision.Table`) under
    gravity (``gravity`` m/s^2, its mass ``mass``), the hand closed to its squeeze posture as in
    :func:`fc_test`, then the palm lifted ``lift`` m along the table's normal in ``lift_time`` s and held
    as long (a slide driven by a stiff position actuator; the hand's weight compensated). Success: the
    object ends within ``max_move`` m of where a rigid hold would carry it and turned less than
    ``max_turn`` deg."""
    import mujoco

    scene = _Scene(urdf, palm, palm_pose, postures, pieces, mesh, protocol, table=table)
    model, data, obj, pr = scene.model, scene.data, scene.obj, protocol
    base, refused = _door("tabletop", scene)
    if refused is not None:
        return {**refused, "lifted": None}
    scene.close()
    p0, q0 = data.xpos[obj].copy(), data.xquat[obj].copy()
    n = np.asarray(table.normal, float)
    steps = int(round(pr.lift_time / pr.timestep))
    turned = 0.0
    for k in range(2 * steps):
        scene.set_targets(scene.squeeze, pr.lift * min(1.0, (k + 1) / steps))
        mujoco.mj_step(model, data)
        turned = max(turned, _turned(q0, data.xquat[obj]))
    off = float(np.linalg.norm(data.xpos[obj] - (p0 + pr.lift * n)))
    rose = float((data.xpos[obj] - p0) @ n)
    ok = off < pr.max_move and turned < pr.max_turn
    return {**base, "success": bool(ok), "directions": [], "lifted": {"rose": rose, "off": off, "turned": turned},
            "message": (f"lifted {rose * 1e3:.0f} mm of {pr.lift * 1e3:.0f}" if ok else
                        f"lost: the object rose {rose * 1e3:.0f} mm of {pr.lift * 1e3:.0f}, {off * 1e3:.0f} mm off a "
                        f"rigid hold, turned {turned:.1f} deg")}


def run_protocol(folder, name: str = "fc", protocol: Protocol = Protocol()) -> dict:
    """:func:`fc_test` (``name`` "fc"), :func:`wrench_test` ("wrench", the run's W_R) or
    :func:`tabletop_test` ("tabletop", the config's table) for the robot grasp folder ``folder`` (a
    path or its :class:`~rexfs.problem.run_folder.RunFolder`: its ``result.json`` and ``config.toml``),
    written to ``benchmark.json`` there and returned."""
    from ..io import write_text_atomic
    from ..problem.resolved import CONFIG
    from ..problem.run_folder import RunFolder
    from ..robots.clearance import build_scene

    run = folder if isinstance(folder, RunFolder) else RunFolder(folder)
    folder = run.path
    result = run.result  # strict: a key twice, NaN, nested too deep ... an InputError naming it
    chosen = result.get("chosen")
    if result.get("job") != "grasp" and "palm_link" not in result:
        raise InputError(f"--protocol {name} needs a robot grasp folder (job = \"grasp\")", source=str(folder))
    if not isinstance(chosen, dict) or not isinstance(chosen.get("postures"), dict):
        spheres = "; --fingers spheres checks the plan without the hand" if name == "wrench" else ""
        raise InputError("no chosen grasp with postures (a grasp run with collision avoidance on writes them)"
                         + spheres, source=run.where, field="chosen.postures")
    placed = run.placement(folder / CONFIG, check=False)  # the folder's config, placed as the pipeline placed it
    R, p = placed.rotation, placed.position
    scene, _ = build_scene(placed.job, R, p)
    palm_pose = (np.asarray(chosen["palm_rotation"], float), np.asarray(chosen["palm_position"], float))
    args = (result["urdf"], result["palm_link"], palm_pose, chosen["postures"], scene.pieces, scene.mesh)
    if name == "tabletop":
        if scene.table is None:
            raise InputError("--protocol tabletop needs a table ([scene] table_height in the config)",
                             source=str(folder / CONFIG), field="scene.table_height")
        block = tabletop_test(*args, scene.table, protocol)
    elif name == "wrench":  # the task's W_R (object frame, as the search saw it) moved into the world
        block = wrench_test(*args, placed.problem.wrench_set.transformed(R, p), protocol)
    else:
        block = fc_test(*args, protocol)
    write_text_atomic(folder / FILE, json.dumps(block, indent=2) + "\n")
    return block
