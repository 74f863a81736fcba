"""The grip force of the squeeze posture (rexfs.robots.squeeze): an internal force, inside the
friction pyramids, pressing every contact as hard as the plan allows; none where the contacts cannot
squeeze the object on their own. The postures themselves: tests/robots/test_allegro_pipeline.py."""

import numpy as np
import pytest

from rexfs.robots.squeeze import FACETS, grip_force


def _internal(points, f):
    c = np.mean(points, axis=0)
    return np.abs(f.sum(0)).max(), np.abs(np.cross(points - c, f).sum(0)).max()


def test_an_antipodal_pair_squeezes_with_the_plans_largest_force():
    X = np.array([[0.05, 0, 0], [-0.05, 0, 0]])
    N = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    f, t = grip_force(X, N, 0.5, rho=2.0)
    assert t == pytest.approx(2.0) and np.allclose(f, [[-2.0, 0, 0], [2.0, 0, 0]], atol=1e-9)


def test_the_grip_is_internal_and_inside_the_cones():
    rng = np.random.default_rng(3)
    N = rng.normal(size=(4, 3))
    N /= np.linalg.norm(N, axis=1)[:, None]
    X = 0.04 * N  # four contacts on a sphere, outward normals
    f, t = grip_force(X, N, 0.4, rho=1.5)
    force, moment = _internal(X, f)
    assert force <= 1e-7 and moment <= 1e-8
    for fi, n in zip(f, N):
        normal = -fi @ n
        tangential = np.linalg.norm(fi + normal * n)
        assert t - 1e-9 <= normal <= 1.5 + 1e-9 and tangential <= 0.4 * normal + 1e-9  # the pyramid is inscribed
    assert FACETS >= 4


def test_contacts_that_cannot_squeeze_get_no_grip():
    X = np.array([[0.0, 0, 0.02], [0.03, 0, 0.02], [0.0, 0.03, 0.02]])  # three contacts on one face, normals up
    N = np.tile([0.0, 0, 1], (3, 1))
    f, t = grip_force(X, N, 0.5, rho=1.0)
    assert t <= 1e-9  # no internal force presses them all
