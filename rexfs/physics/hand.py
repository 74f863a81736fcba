"""The hand of a robot grasp as MuJoCo reads it: the palm link and its subtree of the composed URDF a
``grasp`` result names (:func:`hand_urdf`), the hand the whole-hand protocols of :mod:`.benchmark`
simulate (every link colliding, position-controlled).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET


def hand_urdf(urdf, palm: str) -> str:
    """The URDF text of ``palm`` and its subtree of ``urdf`` (visual elements and ``<mimic>`` dropped),
    with the ``<mujoco>`` compiler extension MuJoCo's URDF compiler reads: absolute mesh paths kept,
    fixed joints kept as bodies (so each link's collision elements stay its geoms, in order)."""
    from ..errors import InputError

    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as e:
        raise InputError(f"the hand model needs the URDF: {type(e).__name__}", source=str(urdf)) from None
    links = {e.get("name"): e for e in root.findall("link")}
    if palm not in links:
        raise InputError(f"no palm link {palm!r}", source=str(urdf), field="palm_link")
    below: dict = {}
    for j in root.findall("joint"):
        below.setdefault(j.find("parent").get("link"), []).append(j)
    out = ET.Element("robot", name="hand")
    ET.SubElement(ET.SubElement(out, "mujoco"), "compiler", strippath="false", fusestatic="false", balanceinertia="true",
                  discardvisual="true")
    stack, joints = [palm], []
    while stack:
        link = links[stack.pop()]
        for v in link.findall("visual"):
            link.remove(v)
        out.append(link)
        for j in below.get(link.get("name"), []):
            for m in j.findall("mimic"):
                j.remove(m)
            joints.append(j)
            stack.append(j.find("child").get("link"))
    out.extend(joints)
    return ET.tostring(out, encoding="unicode")
