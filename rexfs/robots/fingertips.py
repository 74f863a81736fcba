"""Fingertip contact geometry from a hand's URDF: ``"collision"`` reads each finger link's collision
element -- a sphere becomes a :class:`~.ik.FingerSphere` (the Allegro tips), a box the
:class:`~.ik.FingerFace` of its side whose outward normal is nearest the finger's ``normal`` (the
Panda's rubber pads) -- and ``"points"`` takes a named point and outward normal on each link (a
one-vertex :class:`~.ik.FingerFace`). All in the link frame, metres."""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET

import numpy as np

from ..errors import InputError
from ..spatial import rpy_matrix
from .ik import FingerFace, FingerSphere

__all__ = ["MODES", "fingertips"]

MODES = ("collision", "points")


def _floats(text, n, what):
    v = np.array([float(x) for x in (text or "").split()]) if text else np.zeros(n)
    if v.shape != (n,) or not np.isfinite(v).all():
        raise InputError(f"{what}: expected {n} finite numbers, got {text!r}")
    return v


def _from_collision(links, finger: dict, urdf):
    link, index = finger["link"], int(finger.get("collision", 0))
    elements = links[link].findall("collision")
    if not 0 <= index < len(elements):
        raise InputError(f"{urdf}: link {link!r} has {len(elements)} collision elements, no element {index}")
    c = elements[index]
    origin = c.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"), 3, f"{link} collision origin")
    R = rpy_matrix(*_floats(None if origin is None else origin.get("rpy"), 3, f"{link} collision origin"))
    geometry = c.find("geometry")
    sphere, box = geometry.find("sphere"), geometry.find("box")
    if sphere is not None:
        return FingerSphere(link, xyz, float(sphere.get("radius")))
    if box is None:
        shape = next((g.tag for g in geometry), "nothing")
        raise InputError(f"{urdf}: the collision geometry of {link!r} is a {shape}; only spheres and boxes "
                         "give a fingertip (use fingertips = \"points\" with a point and normal on the link)")
    if finger.get("normal") is None:
        raise InputError(f"fingertip {link!r}: a box collision needs the normal of the face that touches")
    half = _floats(box.get("size"), 3, f"{link} box size") / 2
    want = np.asarray(finger["normal"], float)
    k, sign = max(itertools.product(range(3), (1.0, -1.0)), key=lambda ks: ks[1] * R[:, ks[0]] @ want)
    others = [i for i in range(3) if i != k]
    corners = []
    for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1)):  # around the face
        local = np.zeros(3)
        local[k], local[others[0]], local[others[1]] = sign * half[k], a * half[others[0]], b * half[others[1]]
        corners.append(R @ local + xyz)
    return FingerFace(link, np.array(corners), sign * R[:, k])


def fingertips(urdf, fingers, mode: str = "collision") -> tuple:
    """One fingertip per entry of ``fingers`` (dicts ``{"link", "collision", "normal"}`` for
    ``"collision"``, ``{"link", "point", "normal"}`` for ``"points"``) on the links of ``urdf``."""
    root = ET.parse(urdf).getroot()
    links = {e.get("name"): e for e in root.findall("link")}
    out = []
    for finger in fingers:
        if finger["link"] not in links:
            raise InputError(f"{urdf}: no fingertip link {finger['link']!r}")
        if mode == "collision":
            out.append(_from_collision(links, finger, urdf))
        else:
            if finger.get("point") is None or finger.get("normal") is None:
                raise InputError(f"fingertip {finger['link']!r}: fingertips = \"points\" needs a point and a normal")
            out.append(FingerFace(finger["link"], np.asarray(finger["point"], float)[None, :], finger["normal"]))
    return tuple(out)
