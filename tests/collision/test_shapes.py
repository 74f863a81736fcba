"""Support functions against dense samples of each shape, and the URDF reader."""

import numpy as np
import pytest
import trimesh

from rexfs.collision.shapes import Shape, urdf_collision_shapes
from rexfs.errors import InputError
from rexfs.spatial import rpy_matrix

R = rpy_matrix(0.3, -0.7, 1.1)
P = np.array([0.1, -0.2, 0.05])


def _samples(shape: Shape) -> np.ndarray:
    """Points of the shape's boundary in its own frame, from trimesh's primitives (fine meshes)."""
    if shape.kind == "sphere":
        m = trimesh.creation.icosphere(5, shape.radius)
    elif shape.kind == "box":
        m = trimesh.creation.box(2 * shape.half)
    elif shape.kind == "cylinder":
        m = trimesh.creation.cylinder(shape.radius, shape.length, sections=512)
    elif shape.kind == "capsule":
        m = trimesh.creation.capsule(shape.length, shape.radius, count=[128, 128])
    else:
        return shape.vertices
    return np.asarray(m.vertices)


SHAPES = [Shape("sphere", np.eye(3), np.zeros(3), radius=0.03),
          Shape("box", np.eye(3), np.zeros(3), half=np.array([0.01, 0.02, 0.04])),
          Shape("cylinder", np.eye(3), np.zeros(3), radius=0.02, length=0.1),
          Shape("capsule", np.eye(3), np.zeros(3), radius=0.015, length=0.06),
          Shape("hull", np.eye(3), np.zeros(3), vertices=np.random.default_rng(1).normal(size=(40, 3)) * 0.02)]


@pytest.mark.parametrize("shape", SHAPES, ids=[s.kind for s in SHAPES])
def test_support_matches_samples(shape):
    placed = shape.placed(R, P)
    X = _samples(shape) @ R.T + P
    A = np.random.default_rng(0).normal(size=(50, 3))
    exact, sampled = placed.support(A), (A @ X.T).max(axis=1)
    assert np.all(exact >= sampled - 1e-12)  # a support function bounds every point of the shape
    assert np.allclose(exact, sampled, atol=2e-4 * np.linalg.norm(A, axis=1).max())  # and is attained
    c, r = placed.ball()
    assert np.linalg.norm(X - c, axis=1).max() <= r + 1e-12


def test_urdf_collision_shapes_reads_every_kind(tmp_path):
    trimesh.creation.box([0.02, 0.04, 0.06]).export(tmp_path / "part.stl")
    (tmp_path / "r.urdf").write_text("""<robot name="r">
      <link name="a"><collision><origin xyz="0 0 0.1" rpy="0 0 1.5707963267948966"/>
        <geometry><box size="0.1 0.2 0.3"/></geometry></collision>
        <collision><geometry><sphere radius="0.05"/></geometry></collision></link>
      <link name="b"><collision><geometry><cylinder radius="0.01" length="0.2"/></geometry></collision>
        <collision><geometry><capsule radius="0.01" length="0.2"/></geometry></collision>
        <collision><geometry><mesh filename="part.stl" scale="2 2 2"/></geometry></collision></link>
      <joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>""")
    shapes = urdf_collision_shapes(tmp_path / "r.urdf")
    assert [(s.link, s.index, s.shape.kind) for s in shapes] == [
        ("a", 0, "box"), ("a", 1, "sphere"), ("b", 0, "cylinder"), ("b", 1, "capsule"), ("b", 2, "hull")]
    box = shapes[0].shape
    assert box.support(np.array([1.0, 0, 0])) == pytest.approx(0.1)  # the 0.2 side turned onto x
    assert box.support(np.array([0, 0, 1.0])) == pytest.approx(0.25)
    assert shapes[4].shape.support(np.array([0, 0, 1.0])) == pytest.approx(0.06)  # scaled by 2


def test_urdf_collision_shapes_refuses_a_missing_mesh(tmp_path):
    (tmp_path / "r.urdf").write_text('<robot name="r"><link name="a"><collision><geometry>'
                                     '<mesh filename="nowhere.stl"/></geometry></collision></link></robot>')
    with pytest.raises(InputError, match="nowhere.stl"):
        urdf_collision_shapes(tmp_path / "r.urdf")
