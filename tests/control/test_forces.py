"""``rexfs.forces`` / ``ForceController`` against numbers computed elsewhere: the
forces balance the wrench by an independent sum of moments and lie in the exact friction cone by the
contact model's own object-frame check; the linearized minimum-norm value converges as O(1 / L^2) to
the exact minimum-norm SOCP, solved both by cvxpy (an independent formulation) and by rexfs's
Subproblem 2 with the total criterion; an unbalanceable wrench is ``infeasible``; qpsolvers backends
agree; rotations and translations move the forces with the grasp; a run folder's grasp is rebuilt
from its resolved config and a forged friction coefficient is refused."""

import json
import textwrap
from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest

import rexfs
from rexfs import Candidates, ContactModel, ForceController, GraspProblem, InputError
from rexfs import wrench_set as ws
from rexfs.cli import main
from rexfs.control import Grasp
from rexfs.problem.grasp_map import GraspMap
from rexfs.problem.resolved import load_resolved
from rexfs.search.subproblems import Subproblem2
from rexfs.solvers.qp import installed
from rexfs.spatial import axis_angle

from helpers import random_convex_candidates


def wrench_of(points, origin, f, normals=None, tau=None):
    """sum_i (f_i, (p_i - o) x f_i [+ tau_i n_in,i]), written here (2D: the scalar moment)."""
    r = np.asarray(points) - origin
    if r.shape[1] == 2:
        return np.concatenate([f.sum(0), [(r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]).sum()]])
    m = np.cross(r, f).sum(0)
    if tau is not None:
        m = m - (tau[:, None] * normals).sum(0)
    return np.concatenate([f.sum(0), m])


def feasible_grasp(rng, m, dim=3, contact="point", mu=0.5, torsional_mu=0.0, origin=None):
    """m contacts on a random ellipsoid and a wrench (a force and a moment) that exact cones inside
    the model's inscribed 8-gon cone balance (friction mu cos(pi / 8); a soft finger's inscribed cone
    is also shrunk by 1 / sqrt(2), :class:`rexfs.problem.contacts.SoftFinger`): every L >= 8 is feasible."""
    while True:
        c = random_convex_candidates(rng, m, dim, mu)
        o = np.zeros(dim) if origin is None else np.asarray(origin, float)
        model = ContactModel(contact, torsional_mu)
        g = Grasp(GraspMap(c, model, o), tuple(range(m)))
        w = np.concatenate([rng.normal(size=dim), 0.3 * rng.normal(size=1 if dim == 2 else 3)])
        if exact_min_norm(g, w, np.cos(np.pi / 8) / (np.sqrt(2) if model.torsion else 1))[0] == "optimal":
            return g, w


def exact_min_norm(g: Grasp, w, shrink=1.0):
    """min sum |f_i|^2 with the exact cones (of friction shrink mu and torsional friction shrink mu_t),
    written in cvxpy in the object frame (the model's verifier_cones)."""
    data = g.data
    c = data.candidates.with_mu(data.candidates.mu * shrink)
    model = replace(data.model, torsional_mu=data.model.torsional_mu * shrink)
    m, d = c.n, c.dim
    f = cp.Variable((m, d))
    tau = cp.Variable(m) if data.model.torsion else None
    cons = [cp.hstack(list(wrench_expr(c.points - data.origin, f, c.normals, tau))) == -np.asarray(w)]
    for i in range(m):
        for cone, F, T in model.verifier_cones(-c.normals[i], c.mu[i]):
            s = F @ f[i] + (T * tau[i] if tau is not None else 0)
            cons.append({"zero": lambda s: s == 0, "nonneg": lambda s: s >= 0,
                         "soc": lambda s: cp.SOC(s[0], s[1:])}[cone](s))
    prob = cp.Problem(cp.Minimize(cp.sum_squares(f)), cons)
    prob.solve(solver="CLARABEL")
    return ("optimal" if prob.status == "optimal" else prob.status), prob.value


def wrench_expr(r, f, normals, tau):
    if r.shape[1] == 2:
        yield from (cp.sum(f[:, 0]), cp.sum(f[:, 1]), cp.sum(cp.multiply(r[:, 0], f[:, 1]) - cp.multiply(r[:, 1], f[:, 0])))
        return
    yield from (cp.sum(f[:, j]) for j in range(3))
    for j in range(3):
        a, b = (j + 1) % 3, (j + 2) % 3
        mom = cp.sum(cp.multiply(r[:, a], f[:, b]) - cp.multiply(r[:, b], f[:, a]))
        yield mom - (normals[:, j] @ tau if tau is not None else 0)


CASES = [(3, 3, "point", 0.0), (4, 3, "point", 0.0), (3, 2, "point", 0.0), (3, 3, "soft", 0.02), (4, 3, "frictionless", 0.0)]


@pytest.mark.parametrize("m,dim,contact,tmu", CASES)
def test_forces_balance_the_wrench_inside_the_exact_cone(rng, m, dim, contact, tmu):
    g, w = feasible_grasp(rng, m, dim, contact, torsional_mu=tmu) if contact != "frictionless" else frictionless(rng)
    c = g.data.candidates
    for edges in (8, 64):
        sol = rexfs.forces(g, w, edges=edges)
        assert sol.status == "optimal"
        scale = np.abs(w).max()
        res = wrench_of(c.points, g.data.origin, sol.forces, c.normals, sol.torsions) + w
        assert np.abs(res).max() <= 1e-6 * scale
        viol = g.data.model.verifier_violation(sol.forces, sol.torsions, c.normals, c.mu)
        assert viol.max() <= 1e-7 * np.linalg.norm(sol.forces, axis=1).max()
        assert sol.value == pytest.approx((sol.forces ** 2).sum(), rel=1e-12)


def frictionless(rng):
    """4 frictionless contacts on a box and a wrench they balance (pushing along their normals)."""
    p = np.array([[1.0, 0.2, 0.1], [-1.0, -0.1, 0.3], [0.1, 0.0, 1.0], [0.3, -0.2, -1.0]])
    n = np.sign(p) * (np.abs(p) == np.abs(p).max(1, keepdims=True))
    g = Grasp.from_arrays(p, n, 0.0, "frictionless")
    f = -n * rng.uniform(0.5, 1.5, (4, 1))
    return g, -wrench_of(p, np.zeros(3), f)


@pytest.mark.parametrize("m,dim", [(3, 3), (4, 3), (3, 2)])
def test_linearized_value_converges_to_the_exact_socp_as_one_over_edges_squared(rng, m, dim):
    """Point contacts (a soft finger's inscribed cone, the L-gon and the torsion interval shrunk by
    1 / sqrt(2), does not tend to its exact cone). clarabel: osqp's iterations grow with L (the
    benchmark's table), the formulation is what is checked here."""
    g, w = feasible_grasp(rng, m, dim)
    _, exact = exact_min_norm(g, w)
    s2 = Subproblem2(g.data, m, criterion="total").solve(np.arange(m), w)  # sqrt of the min-norm value
    assert s2.status == "optimal" and s2.value ** 2 == pytest.approx(exact, rel=1e-6)
    edges = [8, 16, 64, 256]
    values = [rexfs.forces(g, w, edges=k, solver="clarabel").value for k in edges]
    errors = np.array(values) / exact - 1
    assert (errors >= -1e-6).all()  # inscribed: never below the exact optimum
    if dim == 2:  # the planar Coulomb cone is exactly its two edges: no linearization at all
        assert np.abs(errors).max() <= 1e-6
        return
    assert all(b <= a * (1 + 1e-7) for a, b in zip(values, values[1:]))  # nested L-gons: non-increasing
    for k, v in zip(edges, values):  # the L-gon holds the disk of radius mu cos(pi / L): a sandwich
        assert v <= exact_min_norm(g, w, np.cos(np.pi / k))[1] * (1 + 1e-6)
    assert errors[0] > 1e-4  # friction is active, the check has something to measure
    k2 = errors * np.array(edges) ** 2
    assert k2.max() <= 4 * k2[0] + 1e-3  # O(1 / L^2), with the constant of the 8-gon


def test_unbalanceable_wrench_is_infeasible():
    # two antipodal fingers cannot resist a moment about the line joining them, with any friction
    g = Grasp.from_arrays([[1.0, 0, 0], [-1.0, 0, 0]], [[1.0, 0, 0], [-1.0, 0, 0]], 0.8)
    w = np.array([0, 0, 0, 1.0, 0, 0])
    assert Subproblem2(g.data, 2).solve([0, 1], w).status == "infeasible"
    assert exact_min_norm(g, w)[0] == "infeasible"
    assert rexfs.forces(g, w).status == "infeasible"
    ctl = ForceController(g)
    assert ctl.solve(w).status == "infeasible"
    ok = np.array([0, 0, -1.0, 0, 0, 0])  # then a feasible tick is solved again
    assert ctl.solve(ok).status == "optimal"
    assert ctl.solve(ok).value == pytest.approx(rexfs.forces(g, ok).value, rel=1e-7)


@pytest.mark.parametrize("ratio,exact_ok,qp_ok", [(1.01, False, False), (0.99, True, True)])
def test_friction_limit_on_a_face(ratio, exact_ok, qp_ok):
    # three fingers on one face (outward normal +z): the sum of the forces lies in the same cone, so a
    # tangential load ratio above mu is infeasible exactly, below mu cos(pi / L) feasible linearized
    p = np.array([[0.0, 0, 1], [0.5, 0.2, 1], [-0.3, 0.4, 1]])
    g = Grasp.from_arrays(p, np.tile([0, 0, 1.0], (3, 1)), 0.4, ContactModel("point", edges=256))
    f = np.array([0.4 * ratio, 0.0, -1.0])  # the fingers' total force
    w = -np.concatenate([f, np.cross(p[0], f)])  # all of it through the first finger
    assert (exact_min_norm(g, w)[0] == "optimal") == exact_ok
    assert (rexfs.forces(g, w).status == "optimal") == qp_ok


def test_backends_agree_and_unknown_names_list_the_installed(rng):
    g, w = feasible_grasp(rng, 4)
    ref = rexfs.forces(g, w)
    for name in ("clarabel", "highs"):
        sol = rexfs.forces(g, w, solver=name)
        assert sol.status == "optimal" and sol.solver == name
        assert sol.value == pytest.approx(ref.value, rel=1e-6)
        assert np.abs(sol.forces - ref.forces).max() <= 1e-4 * np.abs(ref.forces).max()
    with pytest.raises(InputError) as e:
        rexfs.forces(g, w, solver="cplex-nope")
    assert len(str(e.value).splitlines()) == 1 and "installed: " + ", ".join(installed()) in str(e.value)


def test_controller_warm_started_matches_one_shot_solves(rng):
    g, w = feasible_grasp(rng, 3)
    tight = ForceController(g, settings={"eps_abs": 1e-8, "eps_rel": 1e-8})
    first = tight.solve(w)
    again = tight.solve(w)
    assert again.iterations < first.iterations  # warm start: the previous tick's solution is the start
    ctl = ForceController(g, weights=[1.0, 2.0, 0.5])
    for t in range(20):
        wt = w + 0.05 * np.sin(0.3 * t + np.arange(6))
        a, b = ctl.solve(wt), rexfs.forces(g, wt, weights=[1.0, 2.0, 0.5], solver="clarabel")
        assert a.status == b.status == "optimal"
        assert a.value == pytest.approx(b.value, rel=1e-6)
        assert a.value == pytest.approx(((a.forces ** 2).sum(1) * [1.0, 2.0, 0.5]).sum(), rel=1e-12)
    assert ctl.solve(np.zeros(6)).value == 0.0
    with pytest.raises(InputError, match="wrench: must be 6 finite numbers"):
        ctl.solve([0.0, 1.0])


def test_a_stalled_tick_falls_back_or_says_numerical_failure(rng):
    g, w = feasible_grasp(rng, 4)
    ref = rexfs.forces(g, w, solver="clarabel")
    stalled = {"max_iter": 1, "polishing": False}  # osqp cannot converge in one iteration
    sol = ForceController(g, settings=stalled).solve(w)
    assert sol.status == "optimal" and sol.solver == "clarabel" and np.array_equal(sol.forces, ref.forces)
    sol = ForceController(g, settings=stalled, fallback=None).solve(w)
    assert sol.status == "numerical_failure" and sol.forces is None  # feasible (HiGHS), so not "infeasible"
    assert rexfs.forces(g, w, settings=stalled).status == "numerical_failure"
    with pytest.raises(InputError, match="fallback: unknown or uninstalled QP solver"):
        ForceController(g, fallback="nope")


def test_frame_and_unit_invariance(rng):
    g, w = feasible_grasp(rng, 3, origin=[0.1, -0.2, 0.05])
    c, o = g.data.candidates, g.data.origin
    base = rexfs.forces(g, w)

    def moved(R, t, scale=1.0, **options):
        cands = Candidates((c.points @ R.T + t) * scale, c.normals @ R.T, c.mu)
        gm = Grasp.from_arrays(cands.points, cands.normals, cands.mu, origin=(R @ o + t) * scale)
        return rexfs.forces(gm, np.concatenate([R @ w[:3], R @ w[3:] * scale]), **options)

    # a signed axis permutation maps every contact frame onto itself (up to a half turn): exact
    R = np.array([[0, -1.0, 0], [0, 0, 1], [-1, 0, 0]])
    sol = moved(R, np.array([3.0, -1.0, 2.0]))
    assert np.abs(sol.forces - base.forces @ R.T).max() <= 1e-6 * np.abs(base.forces).max()
    # a generic rotation turns the L-gons about the normals: equal within the O(1 / L^2) linearization
    R = axis_angle(np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]), 1.1)
    fine = rexfs.forces(g, w, edges=256, solver="clarabel")
    sol = moved(R, np.zeros(3), edges=256, solver="clarabel")
    assert sol.value == pytest.approx(fine.value, rel=1e-3)
    assert np.abs(sol.forces - fine.forces @ R.T).max() <= 0.03 * np.abs(fine.forces).max()
    # millimetres instead of metres: moments x 1000, forces unchanged
    sol = moved(np.eye(3), np.zeros(3), 1000.0)
    assert np.abs(sol.forces - base.forces).max() <= 1e-6 * np.abs(base.forces).max()


CUBE_CSV = textwrap.dedent("""\
    x,y,z,nx,ny,nz
    1,0,0,1,0,0
    -1,0,0,-1,0,0
    0,1,0,0,1,0
    0,-1,0,0,-1,0
    0,0,1,0,0,1
    0,0,-1,0,0,-1
    1,0.3,0.2,1,0,0
    -1,-0.2,0.3,-1,0,0
    """)
CUBE_CONFIG = textwrap.dedent("""\
    name = "cube"
    [candidates]
    file = "cands.csv"
    [task]
    vertices = [[0.0, 0.0, -1.0, 0.0, 0.05, 0.0], [0.2, 0.0, -1.0, 0.0, 0.0, 0.05], [0.0, 0.3, 0.5, 0.05, 0.0, 0.0]]
    [grasp]
    fingers = 3
    mu = 0.5
    [search]
    progress = false
    [output]
    plot = false
    """)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("cube")
    (d / "cands.csv").write_text(CUBE_CSV)
    (d / "case.toml").write_text(CUBE_CONFIG)
    assert main(["run", str(d / "case.toml"), "--out", str(d / "run"), "--quiet"]) == 0
    return d / "run"


def test_a_run_folder_gives_the_grasp_of_its_resolved_problem(run):
    doc = json.loads((run / "result.json").read_text())
    problem = load_resolved(run).problem
    w = problem.wrench_set.vertices[0]
    ref = rexfs.forces(problem, w, doc["contacts"])
    for source in (run, run / "result.json", str(run)):
        sol = rexfs.forces(source, w)
        assert sol.status == "optimal" and np.array_equal(sol.forces, ref.forces)
    result = rexfs.solve(problem)  # the in-memory result of the Python API
    assert np.array_equal(rexfs.forces(result, w).forces, ref.forces)
    assert ForceController(run).solve(w).value == pytest.approx(ref.value, rel=1e-7)


def _copy(run, tmp_path):
    import shutil

    return shutil.copytree(run, tmp_path / "run")


def test_a_forged_mu_is_refused(run, tmp_path):
    d = _copy(run, tmp_path)
    doc = json.loads((d / "result.json").read_text())
    doc["contact_mu"] = [5.0] * len(doc["contact_mu"])  # claims more friction than the run had
    (d / "result.json").write_text(json.dumps(doc))
    with pytest.raises(InputError) as e:
        rexfs.forces(d, [0, 0, -1.0, 0, 0, 0])
    assert str(e.value) == f"{d / 'result.json'}: contact_mu: differs from the run's resolved problem (config.toml + candidates.csv)"


def test_a_forged_candidates_file_is_refused(run, tmp_path):
    d = _copy(run, tmp_path)
    text = (d / "candidates.csv").read_text().replace("0.5,", "5.0,")  # every candidate's mu
    (d / "candidates.csv").write_text(text)
    with pytest.raises(InputError, match="problem.digest: the run names another problem"):
        rexfs.forces(d, [0, 0, -1.0, 0, 0, 0])


def test_input_errors_name_the_field(rng):
    g, w = feasible_grasp(rng, 3)
    problem = GraspProblem(g.data.candidates, ws.from_vertices(w[None]), 3)
    with pytest.raises(InputError, match="contacts: must be distinct integer candidate indices"):
        rexfs.forces(problem, w, [0, 0, 1])
    with pytest.raises(InputError, match="weights: must be 3 positive numbers"):
        rexfs.forces(g, w, weights=[1, -1, 1])
    with pytest.raises(InputError, match="grasp.cone_edges: must be between"):
        rexfs.forces(g, w, edges=2)


def test_the_benchmark_refuses_the_committed_table_for_a_quick_run(monkeypatch):
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "scripts"))
    import bench_forces

    monkeypatch.setattr(bench_forces, "measure", lambda *a, **k: pytest.fail("measured before checking --out"))
    with pytest.raises(SystemExit) as e:
        bench_forces.main(["--quick", "--out", str(bench_forces.RESULTS)])
    assert e.value.code == 2
