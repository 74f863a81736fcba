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


def _sphere_grasp(seed=3, m=4):
    rng = np.random.default_rng(seed)
    N = rng.normal(size=(m, 3))
    N /= np.linalg.norm(N, axis=1)[:, None]
    return 0.04 * N, N


def test_the_stiffness_response_balances_the_load():
    """f(w) = f + B w: for any joint stiffnesses, G B = -I (the springs' forces balance the load, eq. 2's
    sign), and B reduces to the stiffness-weighted least-norm answer: B w minimizes |B w|_{K_c^-1}."""
    from rexfs.robots.squeeze import grasp_map, response

    X, _ = _sphere_grasp()
    rng = np.random.default_rng(5)
    J = rng.normal(size=(12, 16)) * 0.05
    K = rng.uniform(2.0, 8.0, size=16)
    origin = np.array([0.01, -0.02, 0.0])
    B = response(J, K, X, origin)
    G = grasp_map(X, origin)
    assert np.allclose(G @ B, -np.eye(6), atol=1e-9)
    Kc = np.linalg.inv(J @ np.diag(1 / K) @ J.T)
    w = rng.normal(size=6)
    f = B @ w
    null = np.linalg.svd(G)[2][6:].T  # internal forces: f + null z balances w as well
    z = np.linalg.lstsq(null.T @ np.linalg.inv(Kc) @ null, -null.T @ np.linalg.inv(Kc) @ f, rcond=None)[0]
    assert np.linalg.norm(z) <= 1e-8  # no internal force lowers the springs' energy: B w is the springs' answer
    assert response(np.zeros((12, 16)), K, X, origin) is None  # a hand with no stiffness at the contacts


def test_the_grip_that_holds_w_r_keeps_every_vertex_in_its_cone():
    from rexfs.robots.squeeze import CAP, response

    X, N = _sphere_grasp()
    rng = np.random.default_rng(7)
    B = response(rng.normal(size=(12, 16)) * 0.05, np.full(16, 5.0), X, np.zeros(3))
    W = np.array([[0, 0, -0.3, 0, 0, 0], [0.1, 0, -0.3, 0, 0, 0], [0, 0.1, -0.3, 0, 0, 0]])
    f, t = grip_force(X, N, 0.8, rho=1.0, loads=(B, W))
    assert f is not None and t > 0
    force, moment = _internal(X, f)
    assert force <= 1e-7 and moment <= 1e-8
    for w in [np.zeros(6), *W]:
        F = f + (B @ w).reshape(-1, 3)
        for fi, n in zip(F, N):
            normal = -fi @ n
            tangential = np.linalg.norm(fi + normal * n)
            assert t - 1e-9 <= normal <= CAP * 1.0 + 1e-9 and tangential <= 0.8 * normal + 1e-9
    heavy = 50 * W  # past what 2 rho of squeeze can hold: no margin
    assert grip_force(X, N, 0.8, rho=1.0, loads=(B, heavy))[1] <= 1e-9


def test_the_grip_share_is_scale_free_frame_free_and_grows_with_friction():
    """``grip_share`` (the pipeline's ``min_grip`` test): 1 for an antipodal pair, 0 for contacts on one
    face; the same for the object scaled and moved (a share of forces: no length in it); turned, within
    what the pyramids' own turn about each normal allows (each lies between the cones of mu cos(pi/F)
    and mu); never smaller with more friction (every pyramid holds the smaller one)."""
    from rexfs.robots.squeeze import grip_share
    from rexfs.spatial import rpy_matrix

    assert grip_share([[0.05, 0, 0], [-0.05, 0, 0]], [[1.0, 0, 0], [-1.0, 0, 0]], 0.5) == pytest.approx(1.0)
    assert grip_share([[0.0, 0, 0.02], [0.03, 0, 0.02], [0.0, 0.03, 0.02]], np.tile([0.0, 0, 1], (3, 1)), 0.5) \
        == pytest.approx(0.0, abs=1e-9)
    X, N = _sphere_grasp(seed=11, m=3)
    X[:, 2] += 0.03  # three contacts on a cap: some internal force, not an equal one
    share = grip_share(X, N, 0.4)
    assert 1e-3 < share < 1
    assert grip_share(7.0 * X + [0.4, -0.2, 0.9], N, 0.4) == pytest.approx(share, rel=1e-6, abs=1e-9)
    R, shrink = rpy_matrix(0.3, -1.1, 2.0), np.cos(np.pi / FACETS)
    turned = grip_share(X @ R.T, N @ R.T, 0.4)
    assert grip_share(X, N, 0.4 * shrink) - 1e-9 <= turned <= grip_share(X, N, 0.4 / shrink) + 1e-9
    shares = [grip_share(X, N, mu) for mu in (0.2, 0.4, 0.8)]
    assert shares[0] <= shares[1] + 1e-9 <= shares[2] + 2e-9
