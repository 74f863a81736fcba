"""The position tolerance of rexfs.problem.margins (a sound bound): 0 changes nothing; the certified grasp
holds, by an independent SOCP (cvxpy), at fingers moved on the surface within the tolerance, with the
normals of the surface where they land, with forces <= the certified rho (which the nominal rho is
not); the normal spread is the surface's; rexfs verify re-derives the robust problem and rejects a
forged tolerance or force bound. The config parser runs no search: the force bound R is derived in
the search job (rexfs.jobs.force_bound)."""

import json
import tomllib
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
import trimesh

from rexfs.cli import main
from rexfs.config.common import read_toml
from rexfs.config.search import parse_config
from rexfs.errors import InputError
from rexfs.jobs.force_bound import derive_force_bound
from rexfs.problem.margins import BOUND_TOL, Margins, normal_spread_deg, robust, with_moment_box
from rexfs.problem.resolved import problem_digest, resolved_files
from rexfs.search import solve
from rexfs.search.verify import verify_dir

EXAMPLE = Path(__file__).resolve().parents[2] / "configs" / "example_case1.toml"


def _example(**grasp):
    """The example config with ``grasp`` changed, parsed and its force bound derived (as the job does)."""
    return derive_force_bound(_parsed(**grasp))


def _parsed(**grasp):
    doc = read_toml(EXAMPLE)
    doc["grasp"].update(grasp)
    return parse_config(doc, source=str(EXAMPLE), base_dir=EXAMPLE.parent, name_default="example_case1")


def _worst_force(points, normals, mu, vertices, origin):
    """max over the vertices of min max_i |f_i|: forces in the Coulomb cones at ``normals`` (outward) that
    balance each vertex at ``points`` (moments about ``origin``), by cvxpy (every vertex at once: the
    sum of the per-vertex values is separable)."""
    m, d = points.shape
    l = len(vertices)
    r = points - origin
    n_in = -normals
    F = [cp.Variable((l, d)) for _ in range(m)]
    t = cp.Variable(l)
    cons = []
    for i in range(m):
        fn = F[i] @ n_in[i]
        tangential = F[i] - cp.reshape(fn, (l, 1), order="C") @ n_in[i][None, :]
        cons += [cp.norm(tangential, axis=1) <= mu * fn, cp.norm(F[i], axis=1) <= t]
    cons.append(sum(F) == -vertices[:, :d])
    if d == 2:
        moment = sum(r[i, 0] * F[i][:, 1] - r[i, 1] * F[i][:, 0] for i in range(m))
        cons.append(moment == -vertices[:, 2])
    else:
        moment = sum(F[i] @ cp.Constant(_skew(r[i]).T) for i in range(m))  # rows (r_i x f_ij)
        cons.append(moment == -vertices[:, 3:])
    prob = cp.Problem(cp.Minimize(cp.sum(t)), cons)
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == cp.OPTIMAL, prob.status
    return float(t.value.max())


def _skew(r):
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


# ---- 0 is today ---------------------------------------------------------------------------------------

def test_zero_tolerance_is_today():
    base, cfg = _example(), _example(position_tolerance=0.0)
    assert cfg.problem is cfg.nominal and cfg.margins == Margins()
    a, b = solve(base.problem, "fast"), solve(cfg.problem, "fast")
    assert a.rho == b.rho and a.contacts == b.contacts
    assert problem_digest(cfg.problem) == problem_digest(base.problem)
    assert resolved_files(cfg) == resolved_files(base)
    with pytest.raises(InputError, match="need position_tolerance > 0"):
        _example(position_force_bound=1.0)


def test_the_parser_declares_and_the_job_derives_the_force_bound(monkeypatch):
    """Parsing runs no search: the spreads (the surface's) are derived, R is left to the job, which finds
    the value the parse used to find; a recorded R is taken as it is."""
    import rexfs.search

    def no_search(*args, **kwargs):
        raise AssertionError("the config parser ran a search")

    with monkeypatch.context() as m:
        m.setattr(rexfs.search, "solve", no_search)
        declared = _parsed(position_tolerance=0.1)
        recorded = _parsed(position_tolerance=0.1, position_force_bound=2.0)
    assert declared.problem is None and declared.margins.force_bound == 0 and declared.margins.normal_spread_deg
    assert recorded.problem is not None and recorded.margins.force_bound == 2.0
    assert derive_force_bound(recorded) is recorded
    derived = derive_force_bound(declared)
    assert derived.margins.force_bound > 0 and derived.problem is not None
    assert derived.margins.normal_spread_deg == declared.margins.normal_spread_deg


# ---- the bound holds where the fingers land (2D: along the edges) --------------------------------------

def test_planar_grasp_holds_wherever_the_fingers_land():
    d = 0.1
    nominal, cfg = _example(), _example(position_tolerance=d)
    res, base = solve(cfg.problem, "fast"), solve(nominal.problem, "fast")
    R = cfg.margins.force_bound
    assert res.status == "optimal" and res.rho * (1 + BOUND_TOL) <= R <= res.rho * 1.01
    assert max(cfg.margins.normal_spread_deg) == 0  # every candidate farther than d from a corner
    c = nominal.problem.candidates
    idx = list(res.contacts)
    P, N, mu = c.points[idx], c.normals[idx], float(c.mu[0])
    T = np.column_stack([-N[:, 1], N[:, 0]])  # along the edge: the finger stays on its face
    W = nominal.problem.wrench_set
    rng = np.random.default_rng(3)
    shifts = np.vstack([np.array(np.meshgrid(*[[-d, d]] * 3)).reshape(3, -1).T, rng.uniform(-d, d, (12, 3))])
    worst = [_worst_force(P + s[:, None] * T, N, mu, W.vertices, W.origin) for s in shifts]
    assert max(worst) <= res.rho * (1 + 1e-6)  # every landing holds with the certified forces
    assert max(worst) > base.rho * (1 + 1e-3)  # which the nominal certificate does not cover
    # the checker itself: at the candidates' own points it is rexfs's Subproblem 1 of the contacts
    assert _worst_force(P, N, mu, W.vertices, W.origin) == pytest.approx(_sp1(nominal.problem, idx), rel=1e-6)


def _sp1(problem, idx):
    from rexfs import evaluate

    return evaluate(problem, idx, total=False).rho


def test_moment_box_is_every_vertex_plus_every_corner():
    W = _example().problem.wrench_set
    B = with_moment_box(W, 0.5)
    assert len(B) == 2 * len(W) and np.allclose(B.vertices[:, :2], np.repeat(W.vertices[:, :2], 2, axis=0))
    assert np.allclose(np.abs(B.vertices[:, 2] - np.repeat(W.vertices[:, 2], 2)), 0.5)


def test_a_corner_within_the_tolerance_is_refused():
    with pytest.raises(InputError, match="exceeds the friction angle") as e:
        _example(position_tolerance=0.5)
    assert "grasp.position_tolerance" in str(e.value)


# ---- 3D: a curved mesh, the normals of the landing points ----------------------------------------------

@pytest.fixture(scope="module")
def sphere(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sphere")
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    mesh.export(folder / "sphere.stl")
    doc = {"name": "sphere", "object": {"type": "mesh", "file": "sphere.stl"},
           "sampling": {"method": "uniform", "count": 14, "seed": 1},
           "task": {"type": "vertices", "vertices": [[0, 0, -1.0, 0, 0, 0], [0.3, 0, -1.0, 0, 0.01, 0],
                                                     [0, -0.3, -1.0, 0.01, 0, 0], [0, 0, -1.0, 0, 0, 0.01]]},
           "grasp": {"fingers": 3, "mu": 0.8}, "search": {"progress": False}, "output": {"plot": False}}
    return folder, mesh, doc


def _landings(mesh, p, d, rng, count):
    """``count`` surface points within d of p (random points of the ball projected onto the mesh by
    trimesh, kept when within d) and their triangles' normals."""
    q = p + rng.uniform(-d, d, (40 * count, 3))
    on, _, tri = trimesh.proximity.closest_point(mesh, q)
    keep = np.linalg.norm(on - p, axis=1) <= d
    return on[keep][:count], mesh.face_normals[tri[keep]][:count]


def test_mesh_grasp_holds_wherever_the_fingers_land(sphere):
    folder, mesh, doc = sphere
    d = 0.004
    nominal = parse_config(doc, source="sphere", base_dir=folder)
    cfg = derive_force_bound(parse_config({**doc, "grasp": {**doc["grasp"], "position_tolerance": d}}, source="sphere",
                                          base_dir=folder))
    spread = np.array(cfg.margins.normal_spread_deg)
    assert (spread > 1).all() and len(cfg.problem.wrench_set) == 4 * 8
    res, base = solve(cfg.problem, "fast"), solve(nominal.problem, "fast")
    assert res.status == "optimal" and res.rho * (1 + BOUND_TOL) <= cfg.margins.force_bound
    c, W = nominal.problem.candidates, nominal.problem.wrench_set
    idx = list(res.contacts)
    rng = np.random.default_rng(5)
    worst = []
    for _ in range(12):
        land = [_landings(mesh, c.points[i], d, rng, 1) for i in idx]
        P, N = np.vstack([x[0] for x in land]), np.vstack([x[1] for x in land])
        assert (np.degrees(np.arccos(np.clip((N * c.normals[idx]).sum(1), -1, 1))) <= spread[idx] + 1e-9).all()
        worst.append(_worst_force(P, N, 0.8, W.vertices, W.origin))
    assert max(worst) <= res.rho * (1 + 1e-6)
    assert max(worst) > base.rho * (1 + 1e-3)


def test_normal_spread_is_the_surface_within_the_distance(sphere):
    _, mesh, _ = sphere
    # a face's own centroid: the faces within d are its neighbours, whose normals the brute force finds
    tri = mesh.triangles
    p, n = tri.mean(axis=1)[:5], mesh.face_normals[:5]
    d = 0.006
    got = normal_spread_deg(p, n, d, triangles=tri, face_normals=mesh.face_normals)
    dist = np.stack([np.linalg.norm(trimesh.triangles.closest_point(tri, np.tile(q, (len(tri), 1))) - q, axis=1)
                     for q in p])
    want = [np.degrees(np.arccos(np.clip(mesh.face_normals[dist[k] <= d] @ n[k], -1, 1))).max() for k in range(5)]
    assert got == pytest.approx(want, abs=1e-9) and min(got) > 0
    square = np.array([[[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [1.0, 1.0]]])  # ccw: outward (0, -1), (1, 0)
    assert normal_spread_deg([[0.5, 0.0], [0.95, 0.0]], [[0.0, -1.0], [0.0, -1.0]], 0.1,
                             segments=square) == pytest.approx([0.0, 90.0])
    with pytest.raises(InputError, match="from the object's surface"):  # its landings are unknown
        normal_spread_deg([[0.5, 0.01]], [[0.0, -1.0]], 0.1, segments=square)


def test_curved_primitives_and_bare_candidates_are_refused():
    p = _example().problem
    with pytest.raises(InputError, match="needs its force bound"):
        robust(p, Margins(position_tolerance=0.01))
    doc = {"object": {"type": "sphere", "radius": 0.05}, "sampling": {"method": "uniform", "count": 10},
           "task": {"type": "vertices", "vertices": [[0, 0, -1.0, 0, 0, 0]]},
           "grasp": {"fingers": 3, "mu": 0.5, "position_tolerance": 0.001}}
    with pytest.raises(InputError, match="polyhedral surface"):
        parse_config(doc, source="s", base_dir=".")


# ---- rexfs verify ---------------------------------------------------------------------------------------

def test_verify_rederives_and_rejects_a_forged_tolerance(tmp_path):
    doc = read_toml(EXAMPLE)
    doc["grasp"]["position_tolerance"] = 0.05
    doc["search"] = {"method": "fast", "progress": False}
    doc["output"] = {"plot": False}
    import tomli_w

    cfg = tmp_path / "case.toml"
    cfg.write_text(tomli_w.dumps(doc))
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 0
    result = json.loads((out / "result.json").read_text())
    resolved = tomllib.loads((out / "config.toml").read_text())
    R = resolved["grasp"]["position_force_bound"]
    assert result["margins"]["position_tolerance"] == 0.05 and result["margins"]["position_force_bound"] == R
    assert len(resolved["grasp"]["position_normal_spread_deg"]) == 56 and result["rho"] * (1 + BOUND_TOL) <= R
    assert verify_dir(out).ok
    assert verify_dir(out, config=cfg).ok  # from the user's own config: spreads and R derived again
    text = (out / "config.toml").read_text()
    for old, new in (("position_tolerance = 0.05", "position_tolerance = 0.01"),
                     (f"position_force_bound = {R!r}", f"position_force_bound = {0.5 * result['rho']!r}")):
        assert old in text
        (out / "config.toml").write_text(text.replace(old, new))
        rep = verify_dir(out)
        assert not rep.ok and "digest" in rep.problems[0]
    (out / "config.toml").write_text(text.replace(f"position_force_bound = {R!r}", f"position_force_bound = "
                                                  f"{0.5 * result['rho']!r}"))
    result["problem"]["digest"] = problem_digest(parse_config(
        tomllib.loads((out / "config.toml").read_text()), source="x", base_dir=out).problem)  # a careful forger
    (out / "result.json").write_text(json.dumps(result))
    rep = verify_dir(out)
    assert not rep.ok and any("exceeds the force bound" in p for p in rep.problems)


def test_an_upper_bound_method_is_refused_with_a_position_tolerance(tmp_path, capsys):
    """R bounds the optimum only: ``modified`` may return contacts needing more than R (unsound)."""
    doc = read_toml(EXAMPLE)
    doc["grasp"]["position_tolerance"] = 0.05
    doc["search"] = {"method": "modified", "progress": False}
    with pytest.raises(InputError, match="upper bound, not the optimum") as e:
        parse_config(doc, source="s", base_dir=EXAMPLE.parent)
    assert "search.method" in str(e.value)
    import tomli_w

    doc["search"]["method"] = "fast"
    cfg = tmp_path / "case.toml"
    cfg.write_text(tomli_w.dumps(doc))
    capsys.readouterr()
    assert main(["run", str(cfg), "--method", "modified", "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--method" in err[0] and "upper bound" in err[0]
    assert not (tmp_path / "run").exists()
