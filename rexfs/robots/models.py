"""The built-in robot: ABB IRB140 arm + a 3-finger, 9-joint hand (15 joints; see
``scripts/make_robot_urdf.py`` for the dimensions and their sources)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .chain import Chain, load_urdf
from .ik import FingerFace

__all__ = ["BUILTIN_URDF", "PALM_LINK", "FINGERS", "builtin_robot", "builtin_faces", "display_path"]

BUILTIN_URDF = Path(__file__).resolve().parent / "data" / "irb140_hand.urdf"
PALM_LINK = "palm"   # fixed frame at the palm centre, z along the approach direction
FINGERS = ("a", "b", "c")
# inner face of each distal phalanx (distal link frame: z along the phalanx, x radially outward at zero
# spread); the outward normal of the face points toward the palm axis
_FACE = np.array([[-0.008, -0.01, 0.015], [-0.008, 0.01, 0.015], [-0.008, 0.01, 0.048], [-0.008, -0.01, 0.048]])


def builtin_robot() -> Chain:
    return load_urdf(BUILTIN_URDF)


def builtin_faces() -> tuple:
    """One :class:`FingerFace` per finger, in the order a, b, c (0, 120, 240 degrees about the palm z)."""
    return tuple(FingerFace(f"finger_{k}_distal", _FACE, (-1.0, 0.0, 0.0)) for k in FINGERS)


def display_path(path) -> str:
    """``path`` relative to the repository root when inside it (a checkout), else absolute."""
    p = Path(path).resolve()
    root = Path(__file__).resolve().parents[2]
    try:
        return str(p.relative_to(root))
    except ValueError:
        return str(p)
