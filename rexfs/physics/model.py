"""The MuJoCo model of a grasp: the object a free body, each finger a sphere on a
slide joint along its contact normal pushed by a force actuator; every tangential force is MuJoCo's own
Coulomb friction.

Everything is built in the unit scaling of :mod:`rexfs.problem.scaling` (lengths ``(p - p_o) / L``,
forces ``/ F``), so one set of solver settings fits a unitless prism and a YCB scan in metres. The model:

* **object**: one body with a free joint whose frame is W_R's moment origin ``p_o``; mass 1 (internal
  units) and the inertia trimesh computes for the mesh at uniform density (the mesh itself when it is
  watertight, else its convex hull). Gravity is off: W_R already holds the task's loads, and without
  gravity the verdict is quasi-static, so the mass only sets the time scale.
* **collision**, per contact (the report says which): the object's convex hull -- MuJoCo collides a
  mesh geom as its convex hull anyway -- where the planned contact lies on the hull (within
  :data:`ON_HULL`) and the hull's outward normal there is the planned one (within :data:`NORMAL_MATCH`);
  elsewhere (a contact in a concavity, a smoothed normal on a scan, no mesh) a thin tangent pad fixed
  on the object, its outer face through the planned point with the planned normal: the point contact
  the plan is about. Each finger collides with its own geom only (one explicit ``<pair>``).
* **fingers** (:class:`Spheres`): a sphere of radius :data:`FINGER_RADIUS` touching the surface at the planned point, on a
  slide joint along the inward normal ``-n`` (fixed in the tangential directions and in rotation),
  driven by a motor whose control is the normal force; mass :data:`FINGER_MASS`.
* **contacts**: ``condim`` 3 with friction ``mu`` for a point contact, 4 with torsional friction
  ``mu_t / L`` for a soft finger, 1 for a frictionless one (the contact model's force size and
  torsion decide); elliptic cones (eq. 3 itself, not a pyramid); ``solref`` / ``solimp`` of
  :class:`Settings`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..spatial import quat_from_matrix, tangent_frame

FINGER_RADIUS = 0.02  # internal length units: the object's size L is 1
FINGER_MASS = 0.01  # the object's mass is 1
FINGER_DAMPING = 0.01  # slide joint damping (force per velocity): no force at rest
PAD = (0.05, 0.05, 0.01)  # tangent pad half-sizes (tangent, tangent, depth)
ON_HULL = 1e-6  # a contact lies on the hull within this distance (internal units) ...
NORMAL_MATCH = 1e-4  # ... and the hull's outward normal there is the planned one within this angle (rad)


@dataclass(frozen=True)
class Settings:
    """MuJoCo's settings (MJCF ``<option>`` and every contact pair's ``solref`` / ``solimp``).

    ``timestep`` (s, internal time); ``cone`` elliptic: the exact friction cone; ``impratio`` the
    friction-to-normal impedance ratio (large: static friction is stiff, a held contact does not creep);
    ``noslip`` iterations of MuJoCo's post-processing that removes the soft model's residual slip;
    ``iterations`` / ``tolerance`` of the Newton solver; ``solref`` (time constant s, damping ratio) and
    ``solimp`` (impedance) of every contact; ``ramp`` and ``hold`` (s): the finger forces and the wrench
    ramp in linearly together, then are held; ``creep_window`` (s): the hold's last part over which
    a held contact must have stopped slipping (:data:`rexfs.physics.simulate.MAX_CREEP`)."""

    timestep: float = 5e-4
    cone: str = "elliptic"
    impratio: float = 100.0
    noslip: int = 50
    iterations: int = 100
    tolerance: float = 1e-10
    solref: tuple = (0.002, 1.0)
    solimp: tuple = (0.99, 0.999, 0.001, 0.5, 2.0)
    ramp: float = 0.2
    hold: float = 0.5
    creep_window: float = 0.2

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()} | {
            "integrator": "implicitfast", "solver": "Newton", "gravity": [0.0, 0.0, 0.0],
            "finger_radius": FINGER_RADIUS, "finger_mass": FINGER_MASS, "finger_damping": FINGER_DAMPING,
            "units": "the unit scaling of rexfs.problem.scaling: length L, force F, object mass 1"}


def require_mujoco(field: str = "mujoco"):
    """The ``mujoco`` module, or one InputError (naming ``field``) naming the extra that installs it."""
    try:
        import mujoco
    except ImportError:
        from ..errors import InputError

        raise InputError('the physics check needs MuJoCo, which is not installed: pip install "rexfs[physics]"',
                         field=field) from None
    return mujoco


def mass_properties(mesh) -> tuple[np.ndarray, np.ndarray]:
    """(centre of mass (3,), inertia (3, 3) about it) of the trimesh ``mesh`` at unit mass and uniform
    density; the convex hull where the mesh is not a closed, outward-wound solid."""
    solid = mesh if mesh.is_watertight and mesh.volume > 0 else mesh.convex_hull
    return np.array(solid.center_mass, float), np.array(solid.moment_inertia, float) / float(solid.mass)


def on_hull(hull, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Per contact: True where it lies on the convex ``hull`` (trimesh) and one of the hull's faces
    through it has the planned outward normal (module docstring)."""
    n = hull.face_normals
    offset = np.einsum("ij,ij->i", n, hull.triangles[:, 0])
    gap = points @ n.T - offset  # (m, faces): <= 0 inside
    angle = np.arccos(np.clip(normals @ n.T, -1.0, 1.0))
    touching = np.abs(gap) <= ON_HULL
    return (gap.max(axis=1) <= ON_HULL) & (touching & (angle <= NORMAL_MATCH)).any(axis=1)


def _vec(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.ravel(v))


def _frame_quat(n) -> np.ndarray:
    """The quaternion (w, x, y, z) of the frame whose z axis is ``n``."""
    u, v = tangent_frame(n)
    return quat_from_matrix(np.column_stack([u, v, n]))


def pair_attributes(mu: float, condim: int, torsional_mu: float, settings: Settings) -> dict:
    """The attributes of one finger's contact ``<pair>`` (module docstring: ``contacts``)."""
    return {"condim": condim, "friction": [max(mu, 1e-12)] * 2 + [max(torsional_mu, 1e-12), 1e-12, 1e-12],
            "solref": list(settings.solref), "solimp": list(settings.solimp), "margin": 0.0}


def object_geom(i: int, collide: list) -> str:
    """The name of the object geom contact ``i`` collides with (``collide`` of :func:`mjcf`)."""
    return "hull" if collide[i] == "hull" else f"pad{i}"


def mjcf(points, normals, mu, condim: int, torsional_mu: float, mesh, settings: Settings, *,
         spheres: bool = True) -> tuple[str, list]:
    """The MJCF text of the model (module docstring) in internal units: ``points`` / ``normals`` (m, 3)
    the planned contacts, ``mu`` (m,), ``mesh`` the object's trimesh (None: pads only); ``spheres``
    False: the object alone (for fingers another model adds). Returns the text and the
    collision geometry of each contact (``"hull"`` or ``"pad"``)."""
    points, normals = np.asarray(points, float), np.asarray(normals, float)
    if mesh is not None:
        com, inertia = mass_properties(mesh)
        hull = mesh.convex_hull
        collide = ["hull" if h else "pad" for h in on_hull(hull, points, normals)]
    else:
        com = points.mean(axis=0)
        inertia = np.eye(3) * (2 / 5) * max(float(np.linalg.norm(points - com, axis=1).max()), 0.1) ** 2
        hull, collide = None, ["pad"] * len(points)
    s = settings
    I = inertia
    lines = ['<mujoco model="rexfs grasp"><compiler inertiafromgeom="false" angle="radian"/>',
             f'<option timestep="{s.timestep!r}" gravity="0 0 0" cone="{s.cone}" impratio="{s.impratio!r}" '
             f'noslip_iterations="{s.noslip}" iterations="{s.iterations}" tolerance="{s.tolerance!r}" '
             'integrator="implicitfast" solver="Newton"/>']
    if hull is not None and "hull" in collide:
        lines.append(f'<asset><mesh name="hull" vertex="{_vec(hull.vertices)}"/></asset>')
    lines.append('<worldbody><body name="object" pos="0 0 0"><freejoint name="object"/>'
                 f'<inertial pos="{_vec(com)}" mass="1" fullinertia="{_vec([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"/>')
    if "hull" in collide:
        lines.append('<geom name="hull" type="mesh" mesh="hull" contype="0" conaffinity="0"/>')
    for i, (p, n) in enumerate(zip(points, normals)):
        if collide[i] == "pad":
            lines.append(f'<geom name="pad{i}" type="box" size="{_vec(PAD)}" pos="{_vec(p - PAD[2] * n)}" '
                         f'quat="{_vec(_frame_quat(n))}" contype="0" conaffinity="0"/>')
    lines.append("</body>")
    if not spheres:
        return "".join(lines) + "</worldbody></mujoco>", collide
    r, fm = FINGER_RADIUS, FINGER_MASS
    for i, (p, n) in enumerate(zip(points, normals)):
        lines.append(f'<body name="finger{i}" pos="{_vec(p + r * n)}"><joint name="slide{i}" type="slide" '
                     f'axis="{_vec(-n)}" damping="{FINGER_DAMPING!r}"/>'
                     f'<inertial pos="0 0 0" mass="{fm!r}" diaginertia="{_vec([0.4 * fm * r * r] * 3)}"/>'
                     f'<geom name="finger{i}" type="sphere" size="{r!r}" contype="0" conaffinity="0"/></body>')
    lines.append("</worldbody><contact>")
    for i in range(len(points)):
        a = pair_attributes(mu[i], condim, torsional_mu, settings)
        lines.append(f'<pair name="pair{i}" geom1="finger{i}" geom2="{object_geom(i, collide)}" '
                     + " ".join(f'{k}="{v if isinstance(v, int) else _vec(v)}"' for k, v in a.items()) + "/>")
    lines.append("</contact><actuator>")
    lines += [f'<motor name="push{i}" joint="slide{i}" gear="1"/>' for i in range(len(points))]
    lines.append("</actuator></mujoco>")
    return "".join(lines), collide


class Spheres:
    """The fingers of the module docstring: a sphere per contact on a slide joint, its motor's control
    the normal force. The interface :class:`~.simulate.Simulator` drives."""

    name = "spheres"

    def build(self, plan, settings: Settings):
        """(MjModel, MJCF text, the collision geometry per contact, the finger geom names)."""
        import mujoco

        xml, collide = mjcf(plan.points, plan.normals, plan.mu, plan.condim, plan.torsional_mu, plan.mesh, settings)
        return mujoco.MjModel.from_xml_string(xml), xml, collide, [f"finger{i}" for i in range(len(plan.points))]

    def reset(self, model, data) -> None:
        """MuJoCo's initial state (the model's own)."""
        require_mujoco().mj_resetData(model, data)

    def control(self, model, data, normal_forces) -> None:
        """Each finger's motor pushes with its normal force."""
        data.ctrl[:] = normal_forces

    def describe(self) -> dict:
        return {"fingers": self.name, "model": "a sphere per contact on a slide joint along -n, a motor "
                "pushing with the planned normal force; fixed tangentially and in rotation"}
