"""The hand's own geometry in the MuJoCo model of a robot grasp: the fingers of
the composed URDF a ``grasp`` result names, at the found posture, pressing with the planned normal
forces through joint torques.

* **what is kept**: the palm link and every link below it (the URDF's subtree, MuJoCo's own URDF
  compiler; visual elements dropped), welded to the world at the found palm pose. The arm is left
  out: the palm is held where the IK put it, and only the fingers touch the object, so the arm's
  joints and links take no part in the contact physics (an arm's compliance is not modelled).
* **joints**: every hand joint a MuJoCo joint (its URDF limits kept, its effort limit not: the plan's
  forces are what is tested, not the motors) starting at the found angle; a mimic joint is an
  independent joint here (``<mimic>`` dropped), at its found angle.
* **what collides**: only each finger's fingertip geom -- the collision element of its fingertip link
  that :mod:`rexfs.robots.fingertips` took (a sphere or a box) -- with the object's geom of the plan
  (hull or tangent pad, :mod:`.model`), one explicit ``<pair>`` each, as the spheres do; every other
  hand geom has contype = conaffinity = 0. The phalanx collision boxes of postures found without
  collision avoidance cut up to ~2.5 cm into the YCB meshes (results/collision.md), so letting them
  collide would start such a run in deep penetration.
* **units and masses**: the hand is scaled into the unit scaling of the object model (lengths ``/ L``
  about W_R's origin, the object's frame); every moving link's mass is the spheres' ``FINGER_MASS``
  (1 % of the object's) with the inertia of a ball of ``FINGER_RADIUS`` (the verdict is quasi-static:
  the masses only set the time scale, and light fingers follow the object as the spheres do). The
  URDF's joint friction and damping are replaced by :data:`JOINT_DAMPING` (the Allegro's
  ``friction`` of 5 to 12 N m would hold the object by itself, whatever the plan's forces) and its
  joint and effort limits are off (three Allegro joints sit on a limit at the bundled postures: a
  limit stop would press with a force the plan does not have).
* **the normal line**: each contact point -- a point fixed on the fingertip body, where the plan's
  contact is at the found posture -- is held on the line through the planned point along the
  planned normal by a MuJoCo ``connect`` equality to a slider on that line (a body of
  ``FINGER_MASS`` on a slide joint along ``-n``, no actuator): the spheres' slide joint, solved by
  MuJoCo's constraint solver (``solref`` / ``solimp`` of the contacts), so the fingertip is held
  tangentially and free along the normal.
* **control** (every step, from MuJoCo's state): the hand's joint torques ``tau = sum_i J_i(q)^T
  (-f_n,i n_i)`` with ``J_i`` MuJoCo's translational Jacobian (``mj_jac``) at contact point ``i``:
  the plan's normal force along the inward normal, the only force along the normal, so the plan's
  normal forces are what presses; the tangential contact forces are MuJoCo's friction alone (the
  line constraint carries their reaction into the world, as the spheres' joints do). A finger
  direction that moves no contact point (its null space) is held by the joint damping only.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from ..spatial import quat_from_matrix
from .model import FINGER_DAMPING, FINGER_MASS, FINGER_RADIUS, Settings, object_geom, pair_attributes, require_mujoco

JOINT_DAMPING = FINGER_DAMPING  # every hand joint (internal force x length per rad/s; MuJoCo integrates it implicitly)
PREFIX = "hand/"


def hand_urdf(urdf, palm: str) -> str:
    """The URDF text of ``palm`` and its subtree of ``urdf`` (visual elements and ``<mimic>`` dropped),
    with the ``<mujoco>`` compiler extension MuJoCo's URDF compiler reads: absolute mesh paths kept,
    fixed joints kept as bodies (so each link's collision elements stay its geoms, in order)."""
    from ..errors import InputError

    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as e:
        raise InputError(f"the hand model needs the URDF: {type(e).__name__}", source=str(urdf)) from None
    links = {e.get("name"): e for e in root.findall("link")}
    if palm not in links:
        raise InputError(f"no palm link {palm!r}", source=str(urdf), field="palm_link")
    below: dict = {}
    for j in root.findall("joint"):
        below.setdefault(j.find("parent").get("link"), []).append(j)
    out = ET.Element("robot", name="hand")
    ET.SubElement(ET.SubElement(out, "mujoco"), "compiler", strippath="false", fusestatic="false", balanceinertia="true",
                  discardvisual="true")
    stack, joints = [palm], []
    while stack:
        link = links[stack.pop()]
        for v in link.findall("visual"):
            link.remove(v)
        out.append(link)
        for j in below.get(link.get("name"), []):
            for m in j.findall("mimic"):
                j.remove(m)
            joints.append(j)
            stack.append(j.find("child").get("link"))
    out.extend(joints)
    return ET.tostring(out, encoding="unicode")


def _scaled(spec, length: float) -> None:
    """Scale every length of the hand ``spec`` by ``1 / length``; every body with a joint gets
    ``FINGER_MASS``, every joint :data:`JOINT_DAMPING`, no friction, no limits (module docstring)."""
    import mujoco

    k = 1.0 / length
    for b in spec.bodies[1:]:
        b.pos = b.pos * k
        if b.first_joint() is not None:
            b.explicitinertial, b.mass, b.ipos = True, FINGER_MASS, np.zeros(3)
            b.inertia, b.iquat = np.full(3, 0.4 * FINGER_MASS * FINGER_RADIUS ** 2), [1.0, 0.0, 0.0, 0.0]
            b.fullinertia = [np.nan, 0.0, 0.0, 0.0, 0.0, 0.0]  # unset: the diagonal one above
        else:
            b.ipos = b.ipos * k
        for g in b.geoms:
            g.pos, g.contype, g.conaffinity = g.pos * k, 0, 0
            if g.type != mujoco.mjtGeom.mjGEOM_MESH:
                g.size = g.size * k
        for j in b.joints:
            j.pos, j.damping, j.frictionloss, j.armature = j.pos * k, [JOINT_DAMPING, 0.0, 0.0], 0.0, 0.0
            j.limited = j.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
    for m in spec.meshes:
        m.scale = m.scale * k


class Hand:
    """The fingers of a robot grasp as the hand (module docstring): ``urdf`` (the composed one) and its
    ``palm`` link; the palm pose ``(rotation, position)`` and the ``angles`` (rad or m, by URDF joint
    name) of the found posture, in the object frame of the plan (metres); per contact, in the plan's
    order, its fingertip link and the index of the fingertip's collision element on it."""

    name = "hand"

    def __init__(self, urdf, palm: str, pose, angles: dict, tips: list):
        self.urdf, self.palm, self.angles, self.tips = str(urdf), palm, dict(angles), list(tips)
        self.palm_rotation, self.palm_position = (np.asarray(a, float) for a in pose)

    def spec(self, length: float = 1.0):
        """The hand's MjSpec (:func:`hand_urdf`, :func:`_scaled` by ``length``); InputError (one line)
        where the URDF or a mesh it names does not load."""
        mj = require_mujoco()
        text = hand_urdf(self.urdf, self.palm)
        try:
            spec = mj.MjSpec.from_string(text)
            spec.compile()
        except ValueError as e:
            from ..errors import InputError

            raise InputError(f"MuJoCo cannot compile the hand: {str(e).splitlines()[0]}", source=self.urdf) from None
        _scaled(spec, length)
        return spec

    def build(self, plan, settings: Settings):
        """(MjModel, MJCF text, the collision geometry per contact, the fingertip geom names): the object
        model of :func:`.model.mjcf` without spheres, the hand attached at the palm pose."""
        mj = require_mujoco()
        from .model import mjcf

        xml, collide = mjcf(plan.points, plan.normals, plan.mu, plan.condim, plan.torsional_mu, plan.mesh, settings,
                            spheres=False)
        spec = mj.MjSpec.from_string(xml)
        hand = self.spec(plan.length)
        frame = spec.worldbody.add_frame(pos=(self.palm_position - plan.origin) / plan.length,
                                         quat=quat_from_matrix(self.palm_rotation))
        spec.attach(hand, prefix=PREFIX, frame=frame)
        geoms = []
        for i, (link, index) in enumerate(self.tips):
            body = spec.body(PREFIX + link)
            tip = body.geoms[index]
            tip.name = tip.name or f"{PREFIX}tip{i}"
            geoms.append(tip.name)
            spec.add_pair(name=f"pair{i}", geomname1=tip.name, geomname2=object_geom(i, collide),
                          **pair_attributes(plan.mu[i], plan.condim, plan.torsional_mu, settings))
        self.joints = [j.name for j in spec.joints if j.name.startswith(PREFIX)]
        for i, ((link, _), p, n) in enumerate(zip(self.tips, plan.points, plan.normals)):
            line = spec.worldbody.add_body(name=f"line{i}", pos=p)
            line.add_joint(name=f"line{i}", type=mj.mjtJoint.mjJNT_SLIDE, axis=-n, damping=[FINGER_DAMPING, 0, 0])
            line.explicitinertial, line.mass = True, FINGER_MASS
            line.inertia = np.full(3, 0.4 * FINGER_MASS * FINGER_RADIUS ** 2)
            spec.add_equality(name=f"line{i}", type=mj.mjtEq.mjEQ_CONNECT, objtype=mj.mjtObj.mjOBJ_BODY,
                              name1=f"line{i}", name2=PREFIX + link, solref=list(settings.solref),
                              solimp=list(settings.solimp))
        for j in self.joints:
            spec.add_actuator(name=f"tau:{j[len(PREFIX):]}", target=j, trntype=mj.mjtTrn.mjTRN_JOINT)
        model = spec.compile()
        missing = sorted({j[len(PREFIX):] for j in self.joints} - set(self.angles))
        if missing:
            from ..errors import InputError

            raise InputError(f"the posture has no angle for the hand joints {missing}", field="chosen.joint_angles")
        slide = [model.joint(j).type[0] == mj.mjtJoint.mjJNT_SLIDE for j in self.joints]  # a length
        self.qadr = np.array([model.joint(j).qposadr[0] for j in self.joints])
        self.posture = np.array([self.angles[j[len(PREFIX):]] / (plan.length if s else 1.0)
                                 for j, s in zip(self.joints, slide)])
        self.geoms = [model.geom(g).id for g in geoms]
        self._setup(mj, model, plan)
        for i, r in enumerate(self.local):  # the connect anchors: the slider's origin, the contact point on the tip
            model.eq_data[model.equality(f"line{i}").id, :6] = [0.0, 0.0, 0.0, *r]
        return model, spec.to_xml(), collide, geoms

    def _setup(self, mj, model, plan) -> None:
        """At the found posture: each contact's point on its fingertip body (body frame) and
        the degrees of freedom of the hand's joints."""
        data = mj.MjData(model)
        self.reset(model, data)
        mj.mj_forward(model, data)
        self.bodies = [model.body(PREFIX + link).id for link, _ in self.tips]
        self.local = [data.xmat[b].reshape(3, 3).T @ (p - data.xpos[b]) for b, p in zip(self.bodies, plan.points)]
        self.dofs = np.array([model.joint(j).dofadr[0] for j in self.joints])
        self.normals = np.asarray(plan.normals, float)
        self.jacp = np.zeros((3, model.nv))
        self.fk = self.fk_check(mj, model, data, plan)

    def fk_check(self, mj, model, data, plan) -> dict:
        """MuJoCo's own forward kinematics of the found posture (an independent check beside the
        result's pinocchio one): each fingertip geom as MuJoCo compiled it from the URDF, placed by
        MuJoCo, against its contact -- a sphere's touching point ``c - r n`` from the contact point,
        a box: the contact point's distance from the box surface and the angle between the outward
        normal of the nearest face and ``-n`` (metres, rad)."""
        pos, ang = [], []
        for g, p, n in zip(self.geoms, plan.points, plan.normals):
            c, R, h = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3), model.geom_size[g]
            if model.geom_type[g] == mj.mjtGeom.mjGEOM_SPHERE:
                pos.append(float(np.linalg.norm(c - h[0] * n - p)))
                ang.append(0.0)
                continue
            q = R.T @ (p - c)
            k = int(np.argmin(h - np.abs(q)))
            outside = np.maximum(np.abs(q) - h, 0.0)
            pos.append(float(np.linalg.norm(outside) if outside.any() else h[k] - abs(q[k])))
            face = R[:, k] * np.sign(q[k])
            ang.append(float(np.arccos(np.clip(-face @ n, -1.0, 1.0))))
        pos = [e * plan.length for e in pos]
        return {"library": "mujoco", "version": mj.__version__, "position_errors": pos, "normal_errors": ang,
                "max_position_error": max(pos), "max_normal_error": max(ang)}

    def reset(self, model, data) -> None:
        """MuJoCo's initial state with the hand's joints at the found posture."""
        require_mujoco().mj_resetData(model, data)
        data.qpos[self.qadr] = self.posture

    def contact_points(self, data) -> np.ndarray:
        """(m, 3): each contact's point on its fingertip body, where MuJoCo's kinematics puts it now."""
        return np.array([data.xpos[b] + data.xmat[b].reshape(3, 3) @ r for b, r in zip(self.bodies, self.local)])

    def control(self, model, data, normal_forces) -> None:
        """``tau = sum_i J_i^T (-f_n,i n_i)`` (module docstring) on the hand's joint motors."""
        mj = require_mujoco()
        tau = np.zeros(model.nv)
        for b, x, n, fn in zip(self.bodies, self.contact_points(data), self.normals, normal_forces):
            mj.mj_jac(model, data, self.jacp, None, x, b)
            tau -= fn * (self.jacp.T @ n)
        data.ctrl[:] = tau[self.dofs]

    def describe(self) -> dict:
        return {"fingers": self.name, "urdf": self.urdf, "palm_link": self.palm,
                "fingertips": [{"link": link, "collision": index} for link, index in self.tips],
                "joints": [j[len(PREFIX):] for j in self.joints],
                "model": "the palm link and its subtree of the URDF (MuJoCo's URDF compiler), welded at the found "
                         "palm pose (the arm is left out: it takes no part in the contact physics); joints at the "
                         "found angles; tau = J(q)^T (-f_n n) with J MuJoCo's mj_jac at the contact point on the "
                         "fingertip body: the planned normal force presses; each contact point held on its "
                         "normal line by a connect equality to a slider (as the spheres' slide joints); "
                         "tangential forces are MuJoCo's friction; link masses FINGER_MASS; the URDF's joint "
                         "friction, damping and limits off",
                "collides": "only the fingertip geoms, with the object: the phalanx collision boxes cut up to "
                            "~2.5 cm into the YCB meshes in postures found without collision avoidance "
                            "(results/collision.md)",
                "fk_check": self.fk, "link_mass": FINGER_MASS, "joint_damping": JOINT_DAMPING}
