"""The physics check of a grasp in MuJoCo: :mod:`.model` (the MJCF model, the
fingers as spheres pressing with the planned forces), :mod:`.simulate` (one vertex: hold or slip; the
bisections), :mod:`.check` (every vertex, the negative controls, the survival; ``physics.json``, its
plot drawn by :mod:`rexfs.viz.physics_plot`); a robot grasp's whole hand, position-controlled
(:mod:`.hand`: the palm subtree of its URDF), under the task's W_R or the dexterous-grasp benchmark's
protocols: :mod:`.benchmark` (``benchmark.json``). Needs the ``physics`` extra (``mujoco``)."""

from .check import Check, PhysicsRun, check, simulate_dir
from .model import Settings

__all__ = ["Check", "PhysicsRun", "Settings", "check", "simulate_dir"]
