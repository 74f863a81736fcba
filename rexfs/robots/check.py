"""An independent check of a posture by a kinematics library that is not ours: pinocchio builds its
own model from the same URDF file (its own parser, joint limits and forward kinematics), places
every fingertip link at the posture's joint values, and we measure each fingertip against its
contact (the fingertip geometry of :mod:`.fingertips`: a sphere's touching point, or the distance
from the contact point to the placed face, and the normals' angle) and every joint against
pinocchio's limits. Mimic joints are checked against their source (pinocchio, built without
``mimic``, treats them as independent joints).
"""

from __future__ import annotations

import numpy as np

from .ik import POS_TOL, ROT_TOL

__all__ = ["LIBRARY", "check_posture"]

LIBRARY = "pinocchio"
LIMIT_TOL = 1e-7  # rad or m: the tolerance of the IK's own limit check


def _configuration(model, angles: dict):
    import pinocchio as pin

    q = pin.neutral(model)
    for name, value in angles.items():
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 2:  # continuous joint: (cos, sin)
            q[joint.idx_q:joint.idx_q + 2] = np.cos(value), np.sin(value)
        else:
            q[joint.idx_q] = value
    return q


def check_posture(urdf, angles: dict, contacts, mimics=(), *, tol: float = POS_TOL, rot_tol: float = ROT_TOL) -> dict:
    """The ``check`` block of a posture: ``angles`` (every moving joint by URDF name, rad or m),
    ``contacts`` (:class:`~.ik.Contact`: fingertip, world point, outward object normal), ``mimics``
    ``[(joint, source, multiplier, offset)]``. ``ok``: every fingertip within ``tol`` m (and its
    face normal within ``rot_tol`` rad) of its contact, every joint within pinocchio's limits."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    missing = sorted(set(angles) - set(model.names))
    if missing:
        return {"library": LIBRARY, "version": pin.__version__, "ok": False,
                "message": f"pinocchio's model has no joints {missing}"}
    q = _configuration(model, angles)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    tips = []
    for c in contacts:
        placement = data.oMf[model.getFrameId(c.face.link, pin.BODY)]
        perr, nerr = c.face.errors(placement.rotation, placement.translation, c.point, c.normal)
        tips.append({"link": c.face.link, "point": [float(v) for v in c.point], "position_error": perr,
                     "normal_error": nerr})
    joints = []
    for name, value in angles.items():
        jid = model.getJointId(name)
        joint = model.joints[jid]
        if joint.nq == 2:  # continuous: no limits
            continue
        lo, hi = float(model.lowerPositionLimit[joint.idx_q]), float(model.upperPositionLimit[joint.idx_q])
        joints.append({"joint": name, "value": float(value), "lower": lo, "upper": hi,
                       "ok": lo - LIMIT_TOL <= value <= hi + LIMIT_TOL})
    mimic_errors = {j: abs(angles[j] - (m * angles[s] + o)) for j, s, m, o in mimics}
    worst_p = max((t["position_error"] for t in tips), default=0.0)
    worst_n = max((t["normal_error"] for t in tips), default=0.0)
    ok = (worst_p <= tol and worst_n <= rot_tol and all(j["ok"] for j in joints)
          and all(e <= LIMIT_TOL for e in mimic_errors.values()))
    bad = [j["joint"] for j in joints if not j["ok"]]
    off = [j for j, e in mimic_errors.items() if e > LIMIT_TOL]
    message = ("every fingertip on its contact and every joint within its limits" if ok else
               f"fingertips off by {worst_p:.2e} m / {worst_n:.2e} rad" + (f"; joints out of limits: {bad}" if bad
                                                                            else "")
               + (f"; mimic joints off their source: {off}" if off else ""))
    return {"library": LIBRARY, "version": pin.__version__, "ok": bool(ok), "message": message,
            "tolerance": tol, "normal_tolerance": rot_tol, "max_position_error": worst_p,
            "max_normal_error": worst_n, "joints_within_limits": not bad, "fingertips": tips,
            "joints": joints, "mimic_errors": mimic_errors}
