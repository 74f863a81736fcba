"""One URDF from an arm and a hand: the two trees (each optionally cut, :class:`~.models.Model`'s
``keep_below`` / ``drop_below``) joined by a fixed joint ``mount`` from the arm's flange to the
hand's root link, with every mesh path made absolute (``package://NAME/rest`` resolved against the
installed ``share/NAME``, a relative path against its URDF's folder), so that any URDF reader --
ours, yourdfpy, pinocchio, MuJoCo -- reads the same robot from one file.

The file is written once per content to ``$REXFS_CACHE`` (default ``~/.cache/rexfs``)
``/robots/<name>-<digest>.urdf``: the chain, the pinocchio check and the viewer all read it.
"""

from __future__ import annotations

import hashlib
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import write_text_atomic

__all__ = ["Part", "compose", "cache_dir"]

MOUNT_JOINT = "mount"


class Part:
    """A URDF file to take links and joints from: ``keep_below`` keeps that link's subtree only,
    ``drop_below`` removes what hangs under that link (the link stays)."""

    def __init__(self, path, keep_below: str | None = None, drop_below: str | None = None):
        self.path = Path(path)
        try:
            self.root = ET.parse(self.path).getroot()
        except (OSError, ET.ParseError) as exc:
            raise InputError(f"{self.path}: not a readable URDF ({exc})") from None
        joints = self.root.findall("joint")
        children = {}
        for j in joints:
            parent, child = j.find("parent"), j.find("child")
            if parent is not None and child is not None:
                children.setdefault(parent.get("link"), []).append(child.get("link"))
        links = [link.get("name") for link in self.root.findall("link")]
        keep = set(links)
        if keep_below is not None:
            keep = self._subtree(keep_below, children, links)
        if drop_below is not None:
            keep -= self._subtree(drop_below, children, links) - {drop_below}
        self.links = [e for e in self.root.findall("link") if e.get("name") in keep]
        self.joints = [j for j in joints if j.find("child") is not None and j.find("child").get("link") in keep
                       and j.find("parent").get("link") in keep]
        self.materials = self.root.findall("material")
        child_links = {j.find("child").get("link") for j in self.joints}
        roots = [e.get("name") for e in self.links if e.get("name") not in child_links]
        if len(roots) != 1:
            raise InputError(f"{self.path}: expected one root link, found {roots}")
        self.root_link = roots[0]
        self._resolve_meshes()

    def _subtree(self, link, children, links) -> set:
        if link not in links:
            raise InputError(f"{self.path}: no link {link!r}")
        out, frontier = {link}, [link]
        while frontier:
            for c in children.get(frontier.pop(), []):
                out.add(c)
                frontier.append(c)
        return out

    def _resolve_meshes(self) -> None:
        from .models import package_share

        share = None
        for mesh in (m for e in self.links for m in e.iter("mesh")):
            name = mesh.get("filename", "")
            if name.startswith("package://"):
                package, _, rest = name[len("package://"):].partition("/")
                share = share or package_share()
                target = share / package / rest
            elif "://" not in name:
                target = (self.path.parent / name).resolve()
            else:
                continue
            mesh.set("filename", str(target))


def cache_dir() -> Path:
    return Path(os.environ.get("REXFS_CACHE") or Path.home() / ".cache" / "rexfs") / "robots"


def _origin(xyz, rpy) -> ET.Element:
    return ET.Element("origin", xyz=" ".join(repr(float(v)) for v in xyz), rpy=" ".join(repr(float(v)) for v in rpy))


def compose(name: str, arm: Part, hand: Part | None = None, flange: str | None = None, mount=None) -> Path:
    """The URDF file of ``arm`` alone, or of ``arm`` and ``hand`` joined by the fixed joint
    ``mount`` (``(xyz (m), rpy (rad))``, URDF convention: the hand root's frame in the flange's)
    from the link ``flange`` to the hand's root. InputError when a link or joint name is in both."""
    robot = ET.Element("robot", name=name)
    materials = {}
    for part in (arm, hand) if hand is not None else (arm,):
        for m in part.materials:
            materials.setdefault(m.get("name"), m)
    robot.extend(materials.values())
    robot.extend(arm.links + arm.joints)
    if hand is not None:
        for what, a, b in (("link", arm.links, hand.links), ("joint", arm.joints, hand.joints)):
            both = {e.get("name") for e in a} & {e.get("name") for e in b}
            if both:
                raise InputError(f"{arm.path} and {hand.path} both have the {what}s {sorted(both)}")
        if flange not in {e.get("name") for e in arm.links}:
            raise InputError(f"{arm.path}: no flange link {flange!r}")
        xyz, rpy = (np.zeros(3), np.zeros(3)) if mount is None else mount
        joint = ET.Element("joint", name=MOUNT_JOINT, type="fixed")
        joint.extend([ET.Element("parent", link=flange), ET.Element("child", link=hand.root_link), _origin(xyz, rpy)])
        robot.extend(hand.links + hand.joints + [joint])
    text = ET.tostring(robot, encoding="unicode")
    path = cache_dir() / f"{name}-{hashlib.sha256(text.encode()).hexdigest()[:12]}.urdf"
    if not path.is_file():
        write_text_atomic(path, '<?xml version="1.0"?>\n' + text + "\n")
    return path
