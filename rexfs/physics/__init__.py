"""The physics check of a grasp in MuJoCo: :mod:`.model` (the MJCF model, the
fingers as spheres), :mod:`.hand` (a robot result's fingers as the hand's own geometry),
:mod:`.simulate` (one vertex: hold or slip; the bisections), :mod:`.check` (every vertex, the negative
controls, the survival; ``physics.json``, its plot drawn by :mod:`rexfs.viz.physics_plot`). Needs the ``physics`` extra (``mujoco``)."""

from .check import Check, PhysicsRun, check, simulate_dir
from .model import Settings

__all__ = ["Check", "PhysicsRun", "Settings", "check", "simulate_dir"]
