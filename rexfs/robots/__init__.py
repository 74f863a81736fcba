"""Robots: URDF kinematic trees (:mod:`.chain`), inverse kinematics as BMIs (:mod:`.ik`), a
nonlinear IK for cross-checks (:mod:`.nonlinear_ik`), the built-in IRB140 + 3-finger hand and the
registry of example-robot-data arms and hands (:mod:`.models`), arm + hand composition
(:mod:`.compose`), fingertips from a URDF (:mod:`.fingertips`), pinocchio's check of a posture
(:mod:`.check`), ``job = "reach"`` (:mod:`.reach_job`) and the grasp pipeline (:mod:`.pipeline`)."""

from .chain import Chain, load_urdf
from .ik import REACHABLE, UNKNOWN, UNREACHABLE, Contact, FingerFace, FingerSphere, IKProblem, IKResult
from .models import BUILTIN_URDF, MODELS, PALM_LINK, builtin_faces, builtin_robot

__all__ = ["Chain", "load_urdf", "IKProblem", "IKResult", "FingerFace", "FingerSphere", "Contact", "REACHABLE",
           "UNREACHABLE", "UNKNOWN", "BUILTIN_URDF", "PALM_LINK", "MODELS", "builtin_robot", "builtin_faces"]
