"""Robots: URDF kinematic trees (:mod:`.chain`), inverse kinematics as BMIs (:mod:`.ik`), a
nonlinear IK for cross-checks (:mod:`.nonlinear_ik`), the built-in IRB140 + 3-finger hand
(:mod:`.models`), ``job = "reach"`` (:mod:`.reach_job`) and the grasp pipeline (:mod:`.pipeline`)."""

from .chain import Chain, load_urdf
from .ik import REACHABLE, UNKNOWN, UNREACHABLE, Contact, FingerFace, IKProblem, IKResult
from .models import BUILTIN_URDF, PALM_LINK, builtin_faces, builtin_robot

__all__ = ["Chain", "load_urdf", "IKProblem", "IKResult", "FingerFace", "Contact", "REACHABLE", "UNREACHABLE",
           "UNKNOWN", "BUILTIN_URDF", "PALM_LINK", "builtin_robot", "builtin_faces"]
