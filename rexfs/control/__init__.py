"""What a grasp controller needs at run time: :mod:`.force_qp`, the contact forces that balance a
measured wrench (a QP with linearized friction cones, re-solved every tick)."""

from .force_qp import ForceController, ForceSolution, Grasp, forces, grasp_of

__all__ = ["ForceController", "ForceSolution", "Grasp", "forces", "grasp_of"]
