"""Force closure on convex polyhedra with shrunk facets (eq. 15-17): the program picks the facets."""

import numpy as np
import pytest

from rexfs.closure.shapes import PolyhedronSurface, bipyramid
from rexfs.closure.synthesis import independent_check, synthesize_closure
from rexfs.errors import InputError

CUBE = 0.5 * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


def test_cube_h_representation():
    P = PolyhedronSurface(CUBE, 0.2)
    assert P.n_facets == 6 and len(P.vertices) == 8
    # P_s: the shrunk squares (side 0.8) lie on the cube's faces, P_s's other facets cut the edges
    corner = np.array([0.4, 0.4, 0.5])  # corner of the shrunk top square
    assert np.max(P.A_s @ corner - P.b_s) < 1e-12
    assert np.max(P.A_s @ np.array([0.45, 0.0, 0.5]) - P.b_s) > 0  # outside the shrunk facet
    assert np.allclose(np.linalg.norm(P.A_s, axis=1), 1.0)


def test_bipyramid_has_2n_facets():
    for n in (5, 15, 30):
        assert PolyhedronSurface(bipyramid(n), 0.2).n_facets == 2 * n


def test_bad_polyhedron_rejected():
    with pytest.raises(InputError):
        PolyhedronSurface(CUBE, 0.0)
    with pytest.raises(InputError):
        PolyhedronSurface(CUBE[:3], 0.2)


def _check_on_facets(P, r):
    assert r.status == "feasible", r.message
    c = r.check
    assert c["passed"] and c["surface_residual"] < 1e-6 and c["q1_linearized"] > 0 and c["cone_min_slack"] > 0
    s = c["shape"]
    assert s["passed"] and s["normal_error"] < 1e-4 and s["shrunk_polyhedron_violation"] < 1e-6
    # each point on the plane of its facet, inside that facet's shrunk polygon, normal = facet normal
    for p, n, k in zip(r.contact_points, r.contact_normals, s["facets"]):
        assert abs(P.normals_[k] @ p + P.offsets[k]) < 1e-6
        assert np.allclose(n, P.normals_[k])
        assert np.all(P.A_s @ p <= P.b_s + 1e-6)
    assert np.all(np.einsum("ij,ij->i", r.contact_normals, r.forces) < 0)  # push inward


@pytest.mark.parametrize("m", [3, 4])
def test_cube_force_closure(m):
    P = PolyhedronSurface(CUBE, 0.2)
    _check_on_facets(P, synthesize_closure(P, m, 0.5))


@pytest.mark.parametrize("m", [3, 4])
def test_30_facet_bipyramid_force_closure(m):
    P = PolyhedronSurface(bipyramid(15), 0.2)
    assert P.n_facets == 30
    _check_on_facets(P, synthesize_closure(P, m, 0.5))


def test_linearized_cube_four_contacts():
    """Linearized cones on a polyhedron: most SDPs end at AlmostSolved; as proposals they still lead
    to a point that passes every check (seed 0; measured 9 of 10 seeds for 3 and 4 contacts)."""
    P = PolyhedronSurface(CUBE, 0.2)
    r = synthesize_closure(P, 4, 0.5, cone="linearized", n_edges=4, seed=0)
    _check_on_facets(P, r)
    assert r.check["linearized_cone_min_slack"] > 0 and r.check["cone_axis_error"] < 1e-4


def test_linearized_cube_three_contacts_through_inexact_iterates():
    """The configs' instance (cube of side 2, 3 contacts): most of its SDPs end AlmostSolved."""
    P = PolyhedronSurface(2.0 * np.asarray(CUBE, float), 0.2)
    r = synthesize_closure(P, 3, 0.5, cone="linearized", n_edges=4, seed=0)
    _check_on_facets(P, r)
    assert r.bmi.inexact_sdp_calls > 0  # this instance does exercise the inexact path
    # (without it, 9 of 10 seeds end numerical_failure even after the solver's retries, measured)


def test_check_rejects_point_on_an_edge_and_wrong_normal():
    P = PolyhedronSurface(CUBE, 0.2)
    r = synthesize_closure(P, 3, 0.5)
    assert r.status == "feasible"
    pts = r.contact_points.copy()
    k = r.check["shape"]["facets"][0]
    n = P.normals_[k]
    # slide the first point along its facet to the cube's edge: still on the surface, not in P_s
    t = np.cross(n, [1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.cross(n, [0.0, 1.0, 0.0])
    t /= np.abs(t).max()
    pts[0] = -P.offsets[k] * n + 0.5 * t
    chk = independent_check(P, pts, r.forces, 0.5, solver_normals=r.contact_normals)
    assert not chk["shape"]["passed"] and not chk["passed"]
    bad = r.contact_normals.copy()
    bad[1] = -bad[1]
    chk = independent_check(P, r.contact_points, r.forces, 0.5, solver_normals=bad)
    assert chk["shape"]["normal_error"] > 1 and not chk["passed"]
