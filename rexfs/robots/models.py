"""Robot models: the built-in robot (ABB IRB140 arm + a 3-finger, 9-joint hand, 15 joints; see
``scripts/make_robot_urdf.py`` for the dimensions and their sources) and the registry ``MODELS`` of
arms and hands shipped as URDFs by ``example-robot-data`` (the optional extra ``robots``).

A :class:`Model` names a URDF of that package and the links that matter: an arm's ``flange`` (where
a hand is mounted), a hand's ``palm`` and its default ``fingertips`` (link, which collision element,
and for a box the face's outward normal, in the link frame). ``keep_below`` / ``drop_below`` cut a
hand out of a robot URDF that carries one (the Panda's gripper out of ``panda.urdf``) or the arm
without it. The package ships data only (no Python module): its files are found through the
distribution's file list (:func:`model_urdf`), wherever it is installed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .chain import Chain, load_urdf
from .ik import FingerFace

__all__ = ["BUILTIN_URDF", "PALM_LINK", "FINGERS", "builtin_robot", "builtin_faces", "display_path", "Model",
           "MODELS", "DISTRIBUTION", "EXTRA", "model", "model_urdf", "package_share"]

BUILTIN_URDF = Path(__file__).resolve().parent / "data" / "irb140_hand.urdf"
PALM_LINK = "palm"   # fixed frame at the palm centre, z along the approach direction
FINGERS = ("a", "b", "c")
# inner face of each distal phalanx (distal link frame: z along the phalanx, x radially outward at zero
# spread); the outward normal of the face points toward the palm axis
_FACE = np.array([[-0.008, -0.01, 0.015], [-0.008, 0.01, 0.015], [-0.008, 0.01, 0.048], [-0.008, -0.01, 0.048]])

DISTRIBUTION = "example-robot-data"   # the package on the registry, and its share/ folder name
EXTRA = "robots"                      # the rexfs extra that installs it


@dataclass(frozen=True)
class Model:
    """One URDF of ``example-robot-data``: ``urdf`` relative to its ``robots/`` folder; ``flange``
    (arms) the link a hand mounts on; ``palm`` (hands) the palm link; ``fingertips`` the default
    fingers, each a dict ``{"link", "collision" (index among the link's collision elements),
    "normal" (a box's face, link frame)}``; ``keep_below`` keeps only that link and its subtree,
    ``drop_below`` removes the subtree under that link."""

    name: str
    kind: str   # "arm" or "hand"
    urdf: str
    flange: str | None = None
    palm: str | None = None
    fingertips: tuple = ()
    keep_below: str | None = None
    drop_below: str | None = None


def _allegro(side: str) -> Model:
    # thumb last: its tip link is 15.0; each tip link carries one collision sphere (r = 12 mm)
    tips = tuple({"link": f"link_{k}.0_tip"} for k in (3, 7, 11, 15))
    return Model(f"allegro_{side}", "hand", f"allegro_hand_description/urdf/allegro_{side}_hand.urdf",
                 palm="palm_link", fingertips=tips)


MODELS = {m.name: m for m in (
    Model("ur5", "arm", "ur_description/urdf/ur5_joint_limited_robot.urdf", flange="tool0"),
    Model("ur10", "arm", "ur_description/urdf/ur10_joint_limited_robot.urdf", flange="tool0"),
    Model("panda", "arm", "panda_description/urdf/panda.urdf", flange="panda_link8", drop_below="panda_link8"),
    # the rubber pad (collision box 3) of each finger, its face toward the other finger
    Model("panda_gripper", "hand", "panda_description/urdf/panda.urdf", palm="panda_hand",
          fingertips=({"link": "panda_leftfinger", "collision": 3, "normal": [0.0, -1.0, 0.0]},
                      {"link": "panda_rightfinger", "collision": 3, "normal": [0.0, 1.0, 0.0]}),
          keep_below="panda_hand"),
    _allegro("right"),
    _allegro("left"),
)}


def model(name: str, kind: str, field: str) -> Model:
    """The registered model ``name`` of ``kind`` ("arm" or "hand"); InputError naming ``field``."""
    m = MODELS.get(name)
    if m is None or m.kind != kind:
        known = ", ".join(n for n, v in MODELS.items() if v.kind == kind)
        raise InputError(f"unknown {kind} model {name!r} (known: {known})", field=field)
    return m


def package_share() -> Path:
    """``.../share`` of the installed ``example-robot-data`` (the folder holding
    ``example-robot-data/robots/``), found through the distribution's recorded files; InputError
    naming the extra when it is not installed."""
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        dist = distribution(DISTRIBUTION)
    except PackageNotFoundError:
        dist = None
    for f in (dist.files or []) if dist else []:
        if DISTRIBUTION in f.parts[:-1] and f.name.endswith(".urdf"):
            return Path(dist.locate_file(Path(*f.parts[:f.parts.index(DISTRIBUTION)]))).resolve()
    raise InputError(f"the robot models need {DISTRIBUTION}, which is not installed: "
                     f"pip install 'rexfs[{EXTRA}]'")


def model_urdf(m: Model) -> Path:
    """The installed URDF file of model ``m``."""
    path = package_share() / DISTRIBUTION / "robots" / m.urdf
    if not path.is_file():
        raise InputError(f"model {m.name!r}: {path} is missing from the installed {DISTRIBUTION}; "
                         f"reinstall it: pip install --force-reinstall 'rexfs[{EXTRA}]'")
    return path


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
