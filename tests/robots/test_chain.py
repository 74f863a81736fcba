"""URDF trees and forward kinematics: hand-computed poses, yourdfpy's FK, an ElementTree FK."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rexfs.errors import InputError
from rexfs.robots.chain import load_urdf
from rexfs.robots.models import BUILTIN_URDF, builtin_robot


def etree_fk(path, angles, link):
    """An independent URDF reader (ElementTree, rpy and axis by hand) -> world pose of ``link``."""
    root = ET.parse(path).getroot()
    joints = {}
    for j in root.findall("joint"):
        o = j.find("origin")
        xyz = np.array([float(v) for v in (o.get("xyz") if o is not None else "0 0 0").split()])
        r, p, y = [float(v) for v in (o.get("rpy") if o is not None and o.get("rpy") else "0 0 0").split()]
        Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
        Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
        Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
        ax = j.find("axis")
        axis = np.array([float(v) for v in ax.get("xyz").split()]) if ax is not None else np.array([1.0, 0, 0])
        joints[j.find("child").get("link")] = (j.get("name"), j.get("type"), j.find("parent").get("link"),
                                                Rz @ Ry @ Rx, xyz, axis / np.linalg.norm(axis))
    chain = []
    while link in joints:
        chain.append(joints[link])
        link = joints[link][2]
    R, t = np.eye(3), np.zeros(3)
    for name, kind, _, Ro, po, axis in reversed(chain):
        t = R @ po + t
        R = R @ Ro
        if kind != "fixed":
            R = R @ Rotation.from_rotvec(axis * angles.get(name, 0.0)).as_matrix()
    return R, t


def test_builtin_has_15_joints_and_the_irb140_zero_pose():
    c = builtin_robot()
    assert len(c.actuated) == 15
    R, p = c.fk({})["palm"]
    # shoulder (0.070, 0.352) + upper arm 0.360 up + forearm 0.380 + wrist 0.065 + palm 0.040 along x
    assert np.allclose(p, [0.070 + 0.380 + 0.065 + 0.040, 0.0, 0.352 + 0.360])
    assert np.allclose(R[:, 2], [1, 0, 0])  # the palm's approach axis along the forearm


def test_hand_computed_pose_joint_2_and_joint_1():
    c = builtin_robot()
    # joint_2 = +90 deg about y: the upper arm (z) turns to +x, the forearm (x) to -z
    p = c.fk({"joint_2": np.pi / 2})["palm"][1]
    assert np.allclose(p, [0.070 + 0.360, 0.0, 0.352 - 0.380 - 0.065 - 0.040])
    # joint_1 = +90 deg about z turns the zero pose to +y
    p = c.fk({"joint_1": np.pi / 2})["palm"][1]
    assert np.allclose(p, [0.0, 0.555, 0.712])


def test_fk_agrees_with_yourdfpy_and_an_etree_reader():
    import yourdfpy

    c = builtin_robot()
    u = yourdfpy.URDF.load(str(BUILTIN_URDF), load_meshes=False)
    rng = np.random.default_rng(3)
    for _ in range(5):
        a = {n: rng.uniform(c.joint(n).lower, c.joint(n).upper) for n in c.actuated}
        poses = c.fk(a)
        u.update_cfg(np.array([a[n] for n in u.actuated_joint_names]))
        for link in ("palm", "finger_a_distal", "finger_c_proximal", "link_4"):
            T = u.get_transform(link, "base_link")
            assert np.allclose(T[:3, :3], poses[link][0], atol=1e-12) and np.allclose(T[:3, 3], poses[link][1])
            R, t = etree_fk(BUILTIN_URDF, a, link)
            assert np.allclose(R, poses[link][0], atol=1e-12) and np.allclose(t, poses[link][1])


URDF_2R = """<?xml version="1.0"?>
<robot name="two_r">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="{lo}" upper="{hi}" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="1 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="tipj" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="1 0 0"/></joint>
</robot>
"""


def write_2r(tmp_path, lo=-3.1, hi=3.1, text=None):
    p = tmp_path / "two_r.urdf"
    p.write_text(text if text is not None else URDF_2R.format(lo=lo, hi=hi))
    return p


def test_planar_two_link_fk(tmp_path):
    c = load_urdf(write_2r(tmp_path))
    assert c.actuated == ("j1", "j2") and c.root == "base"
    p = c.fk({"j1": np.pi / 2, "j2": -np.pi / 2})["tip"][1]
    assert np.allclose(p, [1, 1, 0])


@pytest.mark.parametrize("text, needle", [
    ("<robot", "not a readable URDF"),
    ('<robot name="x"><link name="a"/><joint name="j" type="floating"><parent link="a"/><child link="b"/>'
     '</joint><link name="b"/></robot>', "floating"),
    ('<robot name="x"><link name="a"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
     '<limit lower="0" upper="1" effort="1" velocity="1"/></joint><link name="b"/>'
     '<joint name="k" type="revolute"><parent link="a"/><child link="c"/><mimic joint="j"/>'
     '<limit lower="0" upper="1" effort="1" velocity="1"/></joint><link name="c"/></robot>', "only prismatic"),
    ('<robot name="x"><link name="a"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
     '<axis xyz="0 0 1"/></joint><link name="b"/></robot>', "limit"),
    ('<robot name="x"><link name="a"/><link name="b"/></robot>', "one root"),
])
def test_malformed_urdfs_give_clear_errors(tmp_path, text, needle):
    with pytest.raises(InputError, match=needle):
        load_urdf(write_2r(tmp_path, text=text))


def test_missing_file_and_unknown_names(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_urdf(tmp_path / "none.urdf")
    c = load_urdf(write_2r(tmp_path))
    with pytest.raises(InputError, match="unknown joint names"):
        c.fk({"elbow": 1.0})
    with pytest.raises(InputError, match="unknown"):
        c.path_to("hand")


_J = ('<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="{kind}"><parent link="a"/>'
      '<child link="b"/><origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
      '<limit lower="{lo}" upper="1" effort="1" velocity="1"/></joint></robot>')


@pytest.mark.parametrize("kind,xyz,rpy,axis,lo", [
    ("revolute", "nan 0 0", "0 0 0", "0 0 1", "-1"),
    ("revolute", "0 0 0", "0 inf 0", "0 0 1", "-1"),
    ("fixed", "0 nan 0", "0 0 0", "0 0 1", "-1"),
    ("revolute", "0 0 0", "0 0 0", "0 nan 1", "-1"),
    ("fixed", "0 0 0", "0 0 0", "nan 0 1", "-1"),
    ("revolute", "0 0 0", "0 0 0", "0 0 1", "nan"),
    ("revolute", "0 0 0", "0 0 0", "0 0 1", "-inf"),
])
def test_non_finite_urdf_values_are_refused_naming_the_joint(tmp_path, kind, xyz, rpy, axis, lo):
    text = _J.format(kind=kind, xyz=xyz, rpy=rpy, axis=axis, lo=lo)
    with pytest.raises(InputError, match=r"two_r\.urdf: joint 'j'") as exc:
        load_urdf(write_2r(tmp_path, text=text))
    assert "non-finite" in str(exc.value) or "limits" in str(exc.value)


def test_non_finite_link_origin_is_refused_naming_the_link(tmp_path):
    text = ('<robot name="x"><link name="a"><inertial><origin xyz="0 nan 0"/><mass value="1"/>'
            '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link><link name="b"/>'
            '<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>')
    with pytest.raises(InputError, match="link 'a': non-finite inertial origin"):
        load_urdf(write_2r(tmp_path, text=text))
