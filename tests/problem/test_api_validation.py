"""The Python API refuses what a config refuses: normals that point into the object
(``Candidates(...)`` and ``Candidates.from_arrays``, ``orientation=`` as ``[candidates] normals``), zero and non-finite
normals; ``GraspProblem`` takes W_R's vertices as a plain array; ``rexfs.WrenchSet`` and its
``gravity`` builder (weight plus pushes and moments), checked against hand-written vertices."""

from __future__ import annotations

import numpy as np
import pytest

import rexfs
from rexfs import Candidates, GraspProblem, InputError, WrenchSet, solve
from rexfs import wrench_set as ws


def _box_faces(half=(0.05, 0.04, 0.1), per_side=3):
    """Candidates on the four side faces and the bottom of a box (m), with outward normals."""
    hx, hy, hz = half
    u = np.linspace(-0.6, 0.6, per_side)
    pts, nrm = [], []
    for axis, h in ((0, hx), (1, hy)):
        for s in (1.0, -1.0):
            for a in u:
                for b in u:
                    p = np.zeros(3)
                    p[axis] = s * h
                    p[1 - axis] = a * (hy if axis == 0 else hx)
                    p[2] = b * hz
                    n = np.zeros(3)
                    n[axis] = s
                    pts.append(p)
                    nrm.append(n)
    for a in u:
        for b in u:
            pts.append([a * hx, b * hy, -hz])
            nrm.append([0.0, 0.0, -1.0])
    return np.array(pts), np.array(nrm)


# ---------------------------------------------------------------------------------------------
# Candidates.from_arrays: the config's normal checks


def test_inward_normals_are_refused_as_a_config_refuses_them(tmp_path):
    P, N = _box_faces()
    with pytest.raises(InputError, match="point into the object") as e:
        Candidates.from_arrays(P, -N, 0.5)
    assert e.value.field == "normals" and 'orientation="inward"' in str(e.value)
    # the same arrays through a CSV file: the config path refuses them too
    f = tmp_path / "c.csv"
    Candidates(P, -N, 0.5, orientation="outward").to_csv(f)
    with pytest.raises(InputError, match="point into the object"):
        Candidates.from_csv(f)


def test_the_plain_constructor_refuses_inward_normals_too():
    """``Candidates(P, -N, mu)`` once solved to 'optimal' with fingers that pull on the object."""
    P, N = _box_faces()
    with pytest.raises(InputError, match="point into the object") as e:
        Candidates(P, -N, 0.5)
    assert e.value.field == "normals" and 'orientation="inward"' in str(e.value)
    flipped = Candidates(P, -N, 0.5, orientation="inward")
    assert np.array_equal(flipped.normals, Candidates(P, N, 0.5).normals)
    assert np.array_equal(Candidates(P, -N, 0.5, orientation="outward").normals, -flipped.normals)
    few = Candidates(P, -N, 0.5, orientation="outward").subset([0, 9])  # rexfs's own copies: no vote on 2 points
    assert few.n == 2


def test_orientation_inward_flips_and_outward_trusts():
    P, N = _box_faces()
    flipped = Candidates.from_arrays(P, -N, 0.5, orientation="inward")
    assert np.array_equal(flipped.normals, Candidates.from_arrays(P, N, 0.5).normals)
    trusted = Candidates.from_arrays(P, -N, 0.5, orientation="outward")
    assert np.array_equal(trusted.normals, -flipped.normals)
    W = [[0, 0, -1, 0, 0, 0], [0.3, 0, -1, 0, 0, 0], [-0.3, 0, -1, 0, 0, 0]]
    r, ref = solve(GraspProblem(flipped, W, 3)), solve(GraspProblem(Candidates(P, N, 0.5), W, 3))
    assert r.status == ref.status == "optimal"
    assert (r.rho, r.contacts) == (ref.rho, ref.contacts)


@pytest.mark.parametrize("orientation", ["up", None, 1, "AUTO"])
def test_an_unknown_orientation_is_refused(orientation):
    P, N = _box_faces()
    with pytest.raises(InputError, match="auto, outward or inward") as e:
        Candidates.from_arrays(P, N, 0.5, orientation=orientation)
    assert e.value.field == "orientation"


@pytest.mark.parametrize("normals,needle", [
    ([[1, 0, 0], [0, 0, 0], [0, 1, 0]], "zero normal"),
    ([[1, 0, 0], [np.nan, 0, 0], [0, 1, 0]], "non-finite"),
    ([[1, 0, 0], [np.inf, 0, 0], [0, 1, 0]], "non-finite"),
])
def test_zero_and_non_finite_normals_are_refused(normals, needle):
    P = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0]])
    with pytest.raises(InputError, match=needle):
        Candidates.from_arrays(P, normals, 0.5)


def test_negative_mu_is_refused():
    P, N = _box_faces()
    with pytest.raises(InputError, match="negative friction"):
        Candidates.from_arrays(P, N, -0.1)


def test_candidates_on_one_face_are_undecided_and_pass():
    """As in a config: one flat face scores 0 and is not refused whatever its normals' sign."""
    P = np.array([[x, y, 0.0] for x in (-1, 0, 1) for y in (-1, 0, 1)])
    up = np.tile([0.0, 0.0, 1.0], (9, 1))
    assert Candidates.from_arrays(P, -up, 0.5).n == 9


# ---------------------------------------------------------------------------------------------
# GraspProblem takes vertices; rexfs.WrenchSet


def test_grasp_problem_takes_plain_vertices():
    P, N = _box_faces()
    c = Candidates.from_arrays(P, N, 0.5)
    p = GraspProblem(c, [[0, 0, -1, 0, 0, 0]], 3)
    assert isinstance(p.wrench_set, WrenchSet)
    assert np.array_equal(p.wrench_set.vertices, [[0, 0, -1, 0, 0, 0]])
    assert np.array_equal(p.wrench_set.origin, [0, 0, 0])
    q = GraspProblem(c, WrenchSet.from_vertices(np.array([[0, 0, -1.0, 0, 0, 0]])), 3)
    r = solve(p)
    assert r.status == "optimal" and r.rho == solve(q).rho
    assert GraspProblem(c, np.array([[0, 0, -1.0, 0, 0, 0], [0, 0.2, -1, 0, 0, 0]]), 3).wrench_set.D == 6


@pytest.mark.parametrize("value,exc,needle", [
    ("abc", TypeError, "wrench_set"), (None, TypeError, "wrench_set"), ([["a", 0, 0]], TypeError, "wrench_set"),
    ({"vertices": []}, TypeError, "wrench_set"), ([[0, 0, -1]], InputError, "components"),
    ([[0, 0, -1, 0]], InputError, "components"), ([[0, 0, np.nan, 0, 0, 0]], InputError, "non-finite"),
])
def test_grasp_problem_refuses_what_is_no_wrench_set(value, exc, needle):
    P, N = _box_faces()
    with pytest.raises(exc, match=needle):
        GraspProblem(Candidates(P, N, 0.5), value, 3)


def test_wrench_set_is_exported_at_the_top_level():
    assert rexfs.WrenchSet is ws.WrenchSet and "WrenchSet" in rexfs.__all__
    assert WrenchSet.from_vertices([[1, 0, 0]]).dim == 2


def _same_rows(a, b):
    key = lambda v: sorted(map(tuple, np.round(np.asarray(v, float), 12)))  # noqa: E731
    return key(a) == key(b)


def test_gravity_with_pushes_equals_the_hand_written_vertices():
    """0.6 kg at (0, 0, 0.1) m plus 1 N pushes along +-x, +-y: the configs' vertices
    ``(p_x, p_y, -m g, (c x f))``, c x f = (-0.1 f_y, 0.1 f_x, 0) (the weight-only vertex is interior)."""
    W = WrenchSet.gravity(0.6, [0, 0, 0.1], pushes=1.0)
    F = -0.6 * 9.81
    hand = [[1, 0, F, 0, 0.1, 0], [-1, 0, F, 0, -0.1, 0], [0, 1, F, -0.1, 0, 0], [0, -1, F, 0.1, 0, 0]]
    assert _same_rows(W.vertices, hand)
    assert np.array_equal(W.origin, [0, 0, 0])
    # the configs' form, with the (redundant) weight alone: the same optimum
    P, N = _box_faces()
    c = Candidates.from_arrays(P, N, 0.5)
    r = solve(GraspProblem(c, W, 3))
    assert r.status == "optimal"
    assert solve(GraspProblem(c, [[0, 0, F, 0, 0, 0], *hand], 3)).rho == pytest.approx(r.rho, rel=1e-9)


def test_gravity_2d_with_a_moment_box_and_an_origin():
    """2D: weight along -y, pushes along +-x, moments (c - o) x f + [-M, M]."""
    W = WrenchSet.gravity(2.0, [0.5, 1.0], pushes=3.0, moment=0.25, g=10.0, origin=[0.5, 0.0])
    # r = c - o = (0, 1); m = r_x f_y - r_y f_x = -f_x
    hand = [[fx, -20.0, -fx + e] for fx in (3.0, -3.0) for e in (0.25, -0.25)]
    assert _same_rows(W.vertices, hand)
    assert np.array_equal(W.origin, [0.5, 0.0])


def test_gravity_with_explicit_pushes_and_no_mass():
    """An array of pushes: any force in the hull of 0 and them (the origin stays a vertex here)."""
    W = WrenchSet.gravity(0.0, [0, 0, 0], pushes=[[0, 0, 2.0]])
    assert _same_rows(W.vertices, [[0, 0, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0]])


@pytest.mark.parametrize("kwargs,exc,field", [
    ({"mass": -1.0}, InputError, "mass"), ({"mass": "1"}, TypeError, None), ({"mass": np.nan}, InputError, "mass"),
    ({"com": [0, 0, 0, 0]}, InputError, "com"), ({"pushes": -1.0}, InputError, "pushes"),
    ({"pushes": [[1.0, 0.0]]}, InputError, "pushes"), ({"moment": -0.1}, InputError, "moment"),
    ({"g": True}, TypeError, None),
])
def test_gravity_refuses_bad_values_naming_them(kwargs, exc, field):
    args = {"mass": 1.0, "com": [0, 0, 0]} | kwargs
    with pytest.raises(exc) as e:
        WrenchSet.gravity(args.pop("mass"), args.pop("com"), **args)
    if field:
        assert e.value.field == field
