"""The clarabel SDP adapter, the BMI program builder and its lifting, and Algorithm 1."""

import json

import numpy as np
import pytest
import scipy.sparse as sp

from rexfs.bmi import Program, solve_bmi
from rexfs.errors import InputError
from rexfs.solvers.clarabel_conic import solve
from rexfs.solvers.conic import ConicProblem, Nonnegative, PSDTriangle, Zero, psd_triangle_index, smat, svec


def _in_cone(v):
    """Feasibility program: z = v (zero cone), z in the PSD cone."""
    d = v.size
    n = int(round((np.sqrt(8 * d + 1) - 1) / 2))
    A = sp.vstack([sp.eye(d), -sp.eye(d)]).tocsc()
    return solve(ConicProblem(np.zeros(d), A, np.concatenate([v, np.zeros(d)]), [Zero(d), PSDTriangle(n)]))


def test_svec_order_scale_and_roundtrip():
    rows, cols, scale = psd_triangle_index(3)
    assert list(zip(rows, cols)) == [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)]
    assert np.allclose(scale, [1, np.sqrt(2), 1, np.sqrt(2), np.sqrt(2), 1])
    rng = np.random.default_rng(0)
    B = rng.normal(size=(5, 5))
    M = B + B.T
    assert np.allclose(smat(svec(M)), M)
    C = rng.normal(size=(5, 5))
    C = C + C.T
    assert np.isclose(svec(M) @ svec(C), np.trace(M @ C))


def test_random_psd_accepted_and_indefinite_rejected():
    rng = np.random.default_rng(1)
    for n in (2, 3, 5):
        B = rng.normal(size=(n, n - 1))  # rank-deficient PSD: on the boundary
        M = B @ B.T + 1e-3 * np.eye(n)
        assert np.linalg.eigvalsh(M)[0] > 0
        assert _in_cone(svec(M)).status == "optimal"
        w, V = np.linalg.eigh(M)
        w[0] = -0.1
        assert _in_cone(svec(V @ np.diag(w) @ V.T)).status == "infeasible"
    # the sqrt(2) scaling: [[1, a], [a, 1]] is PSD iff |a| <= 1
    assert _in_cone(svec(np.array([[1, 0.99], [0.99, 1]]))).status == "optimal"
    assert _in_cone(svec(np.array([[1, 1.01], [1.01, 1]]))).status == "infeasible"


def test_solved_sdp_slack_is_psd_and_value_is_min_eigenvalue():
    rng = np.random.default_rng(2)
    n = 4
    C = rng.normal(size=(n, n))
    C = C + C.T
    d = n * (n + 1) // 2
    # min <C, X> s.t. trace X = 1, X PSD; z = svec(X); <C, X> = svec(C)'z
    trace_row = svec(np.eye(n))
    A = sp.vstack([sp.csr_matrix(trace_row), -sp.eye(d)]).tocsc()
    b = np.concatenate([[1.0], np.zeros(d)])
    sol = solve(ConicProblem(svec(C), A, b, [Zero(1), PSDTriangle(n)]))
    assert sol.status == "optimal"
    assert np.isclose(sol.value, np.linalg.eigvalsh(C)[0], atol=1e-7)
    S = smat(sol.s[1:])
    assert np.linalg.eigvalsh(S)[0] >= -1e-7
    assert np.isclose(np.trace(S), 1.0, atol=1e-8)


def test_adapter_retries_once_with_more_iterations():
    sol = solve(ConicProblem(np.array([1.0]), sp.csc_matrix([[-1.0]]), np.array([-1.0]), [Nonnegative(1)]),
                settings={"max_iter": 1})
    assert sol.retried and sol.status == "optimal" and np.isclose(sol.x[0], 1.0, atol=1e-7)


def test_expressions_and_input_errors():
    p = Program()
    x, y = p.new_vars(2, "v")
    e = 2 * x * y - (x - 1) * (x + 1) + 3
    assert np.isclose(e.value([2.0, 5.0]), 2 * 10 - 3 + 3)
    assert e.degree == 2
    with pytest.raises(InputError):
        _ = (x * y) * x
    with pytest.raises(InputError):
        p.add_lmi([[x, y], [0.0, x]])
    with pytest.raises(InputError):
        p.minimize(x * x)


def test_lifting_blocks_are_connected_components():
    p = Program()
    a, b, c, d, e = p.new_vars(5)
    p.add_eq(a * b - 1)
    p.add_eq(b * c - 2)
    p.add_ineq(d * d >= 1)
    p.add_eq(e - 3)  # linear only: in no block
    L = p.lift()
    assert sorted(map(list, L.blocks)) == [[0, 1, 2], [3]]
    # every entry of each block is created, including the unused X_ac, X_aa, ... (free variables)
    assert L.n_z == 5 + 6 + 1
    assert L.cones[-2:] == [PSDTriangle(4), PSDTriangle(2)]


def _xy_program():
    """x y = 1, x + y = 3: two rank-one solutions, (3 -+ sqrt 5) / 2."""
    p = Program()
    x, y = p.new_vars(2)
    p.add_eq(x * y - 1)
    p.add_eq(x + y - 3)
    return p


def test_sequential_sdp_finds_a_certified_point():
    p = _xy_program()
    r = solve_bmi(p, seed=3)
    assert r.status == "feasible"
    assert sorted(r.x) == pytest.approx(sorted([(3 - np.sqrt(5)) / 2, (3 + np.sqrt(5)) / 2]), abs=1e-5)
    assert p.evaluate(r.x) <= 1e-6  # stops at the first iterate satisfying the constraints
    json.dumps(r.to_dict())
    strict = solve_bmi(p, seed=3, lemma1=True)  # the paper's rule: also t_k < tol
    assert strict.status == "feasible" and strict.t_history[-1] < 1e-6 and p.evaluate(strict.x) <= 1e-6
    assert strict.sdp_calls >= r.sdp_calls


def test_bmi_with_lmi_soc_and_inequality():
    p = Program()
    x, y = p.new_vars(2)
    p.add_lmi([[x, 1.0], [1.0, y]])  # x, y >= 0 and x y >= 1
    p.add_eq(x * y - 2)
    p.add_ineq(3 - x >= 0)
    p.add_soc([2.5 - y, 0.1 * x])
    r = solve_bmi(p)
    assert r.status == "feasible"
    x0, y0 = r.x
    assert abs(x0 * y0 - 2) < 1e-6 and x0 <= 3 + 1e-9 and abs(0.1 * x0) <= 2.5 - y0 + 1e-9


def test_infeasible_relaxation_and_its_certificate():
    p = Program()
    x, y = p.new_vars(2)
    p.add_eq(x * x + y * y - 1)  # the unit circle never meets x + y = 3
    p.add_eq(x + y - 3)
    r = solve_bmi(p)
    assert r.status == "infeasible" and r.x is None and r.sdp_calls == 1
    L = p.lift()
    z = r.certificate
    # Farkas: A'z = 0, b'z < 0, z in the dual cone (zero cone: free; PSD: self-dual)
    assert np.abs(L.A.T @ z).max() < 1e-6 * np.abs(z).max()
    assert L.b @ z < 0
    assert L.cones[-2:] == [PSDTriangle(2), PSDTriangle(2)]  # x*x and y*y: two components
    for k in (1, 2):
        zk = z[len(z) - 3 * k: len(z) - 3 * (k - 1)]
        assert np.linalg.eigvalsh(smat(zk))[0] >= -1e-7 * np.abs(z).max()


def test_solver_failure_inside_the_loop(solver_status):
    solver_status("MaxIterations", from_call=2)
    p = _xy_program()
    r = solve_bmi(p)
    assert r.status == "numerical_failure" and r.iteration == 1 and r.sdp_calls == 2


def test_inexact_iterates_are_proposals_only(solver_status):
    """AlmostSolved iterates: numerical_failure by default; with accept_inexact they are used, counted,
    and the outcome still needs the direct check; an inexact relaxation never proves infeasibility."""
    solver_status("AlmostSolved")
    p = _xy_program()
    assert solve_bmi(p).status == "numerical_failure"
    r = solve_bmi(p, accept_inexact=True)
    assert r.status == "feasible" and r.inexact_sdp_calls == r.sdp_calls and r.violation <= 1e-6
    q = Program()
    (u,) = q.new_vars(1)
    q.add_eq(u * u + 1)  # infeasible, but the relaxation status is not trusted when inexact
    assert solve_bmi(q, accept_inexact=True, max_iter=3).status != "infeasible"


def test_max_iter_gives_unknown():
    p = _xy_program()
    r = solve_bmi(p, max_iter=0)
    assert r.status == "unknown" and r.iteration == 0
