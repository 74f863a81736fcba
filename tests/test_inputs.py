"""Bad input ends in one line naming the file and the field (exit 2, nothing written) -- or, in the
Python API, in an InputError / TypeError naming the argument; never a traceback or a wrong answer."""

import json
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

import rexfs
from rexfs import Candidates, ContactModel, GraspProblem, InputError
from rexfs import wrench_set as ws
from rexfs.problem.candidates import orientation_score
from rexfs.cli import main
from rexfs.data import ycb_meshes
from rexfs.config.search import load_config
from rexfs.exit_codes import BAD_INPUT, INTERNAL

ROOT = Path(__file__).resolve().parents[1]
YCB = sorted(ycb_meshes().glob("*.obj"))

from helpers import SQUARE_CONFIG as BASE, SQUARE_CSV, write_square as write


def refused(capsys, argv, *needles, out=None):
    """Run the CLI; assert exit 2 with one line naming every needle, no traceback, ``out`` not created."""
    code = main(argv)
    cap = capsys.readouterr()
    assert code == BAD_INPUT, cap.err
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rexfs: error: "), cap.err
    assert "Traceback" not in cap.err + cap.out
    for n in needles:
        assert n in lines[0], lines[0]
    if out is not None:
        assert not Path(out).exists()
    return lines[0]


def run_refused(tmp_path, capsys, config=BASE, *needles, csv=SQUARE_CSV):
    cfg = write(tmp_path, config, csv)
    out = tmp_path / "out"
    return refused(capsys, ["run", str(cfg), "--out", str(out)], "case.toml", *needles, out=out)


# ---------------------------------------------------------------------------------------------
# 1. config files


@pytest.mark.parametrize("raw", [b'name = "caf\xe9"\n[grasp]\nfingers = 2\n', b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe\x00",
                                 bytes(range(256))])
def test_config_that_is_not_utf8_is_refused_naming_the_file(tmp_path, capsys, raw):
    line = run_refused(tmp_path, capsys, raw, "not UTF-8")
    assert "offset" in line


def test_config_with_a_utf8_bom_is_read(tmp_path):
    cfg = write(tmp_path, b"\xef\xbb\xbf" + BASE.encode())
    assert load_config(cfg).problem.candidates.n == 6


@pytest.mark.parametrize("old,new,field", [
    ("[-0.1, 0.0, -0.02]", "[-1e300, 0.0, -0.02]", "task.vertices[1][0]"),
    ("[-0.1, 0.0, -0.02]", "[-0.1, nan, -0.02]", "task.vertices[1][1]"),
    ("[-0.1, 0.0, -0.02]", "[-0.1, 0.0, inf]", "task.vertices[1][2]"),
    ("mu = 0.3", "mu = 2e15", "grasp.mu"),
    ("mu = 0.3", "mu = nan", "grasp.mu"),
    ("fingers = 3", "fingers = 100000000000000000", "grasp.fingers"),
])
def test_every_config_number_is_finite_and_of_sane_magnitude(tmp_path, capsys, old, new, field):
    run_refused(tmp_path, capsys, BASE.replace(old, new), field)


def test_cone_edges_is_bounded_before_anything_is_allocated(tmp_path, capsys):
    cfg = BASE.replace("mu = 0.3", "mu = 0.3\ncone_edges = 100000000")
    t0 = time.perf_counter()
    run_refused(tmp_path, capsys, cfg, "grasp.cone_edges", "between 3 and 1024")
    assert time.perf_counter() - t0 < 5
    run_refused(tmp_path, capsys, BASE.replace("mu = 0.3", "mu = 0.3\ncone_edges = 2"), "grasp.cone_edges")


def test_cone_edges_1e8_in_3d_is_refused_fast(tmp_path, capsys):
    cfg = tmp_path / "prism.toml"
    cfg.write_text('[object]\ntype = "paper_prism"\n[grasp]\nfingers = 3\nmu = 0.3\ncone_edges = 1e8\n')
    t0 = time.perf_counter()
    refused(capsys, ["run", str(cfg), "--out", str(tmp_path / "o")], "prism.toml", "grasp.cone_edges",
            out=tmp_path / "o")
    assert time.perf_counter() - t0 < 5


@pytest.mark.parametrize("tol", ["10", "1e-12", "0.5", "-1"])
def test_search_tol_outside_its_range_is_refused(tmp_path, capsys, tol):
    run_refused(tmp_path, capsys, BASE + f"tol = {tol}\n", "search.tol")


def test_search_tol_at_the_range_ends_is_accepted(tmp_path):
    from rexfs.search.arguments import TOL_MAX, TOL_MIN

    for tol in (TOL_MIN, TOL_MAX):
        assert load_config(write(tmp_path, BASE + f"tol = {tol!r}\n")).tol == tol


@pytest.mark.parametrize("sampling,field", [
    ('[sampling]\nmethod = "count"\ncount = 1000000000000\n', "sampling.count"),
    ('[sampling]\nmethod = "spacing"\nspacing = 1e-12\n', "sampling.spacing"),
])
def test_samplings_that_would_not_fit_are_refused_up_front(tmp_path, capsys, sampling, field):
    cfg = '[object]\ntype = "paper_case1"\n[task]\ntype = "paper_planar"\n[grasp]\nfingers = 2\nmu = 0.3\n' + sampling
    run_refused(tmp_path, capsys, cfg, field, "1,000,000")


def test_prism_cells_that_would_not_fit_are_refused(tmp_path, capsys):
    cfg = '[object]\ntype = "paper_prism"\n[sampling]\ncells = [100000, 100000]\n[grasp]\nfingers = 3\nmu = 0.3\n'
    run_refused(tmp_path, capsys, cfg, "sampling.cells")


def test_gravity_polygon_sides_are_bounded(tmp_path, capsys):
    cfg = BASE.replace("vertices = [[0.1, 0.0, 0.02], [-0.1, 0.0, -0.02], [0.0, -0.2, 0.0]]",
                       'type = "gravity"\nweight = [0, -1]\nregion = "ball"\nsize = 0.1\nsides = 100000000')
    run_refused(tmp_path, capsys, cfg, "task.sides")


def test_reach_samples_beyond_the_limit_are_refused_with_the_estimate(tmp_path, capsys):
    cfg = tmp_path / "reach.toml"
    cfg.write_text('job = "reach"\n[reach]\nbox_lower = [0, 0, 0]\nbox_upper = [1, 1, 1]\nsamples = 1e11\n')
    t0 = time.perf_counter()
    line = refused(capsys, ["run", str(cfg), "--out", str(tmp_path / "o")], "reach.toml", "reach.samples",
                   "1,000,000", "GB", out=tmp_path / "o")
    assert "2.4e+03 GB" in line
    assert time.perf_counter() - t0 < 20
    cfg.write_text('job = "reach"\n[reach]\nbox_lower = [0, 0, 0]\nbox_upper = [1, 1, 1]\ngrid = [1000, 1000, 1000]\n')
    refused(capsys, ["run", str(cfg), "--out", str(tmp_path / "o")], "reach.grid", out=tmp_path / "o")


# ---------------------------------------------------------------------------------------------
# 2. candidate CSVs


def test_csv_with_a_utf8_bom_is_accepted(tmp_path):
    cfg = write(tmp_path, csv="\ufeff" + SQUARE_CSV)
    assert load_config(cfg).problem.candidates.n == 6


@pytest.mark.parametrize("csv,field,needle", [
    ("x,y,nx,ny,nx\n" + "\n".join(r + ",1" for r in SQUARE_CSV.splitlines()[1:]), "header", "nx given more than once"),
    (SQUARE_CSV.replace("1,0.5,1,0", "1_0,0.5,1,0"), "x", "'1_0'"),
    (SQUARE_CSV.replace("1,0.5,1,0", "1,0.5,1,1e300"), "ny", "exceeds the limit"),
    (SQUARE_CSV.replace("1,0.5,1,0", "1,0.5,1,nan"), "ny", "non-finite"),
    ("x,y,nx,ny,label\n" + "\n".join(r + ",1.5" for r in SQUARE_CSV.splitlines()[1:]), "label", "integer"),
    ("x,y,nx,ny,label\n" + "\n".join(r + ",edge" for r in SQUARE_CSV.splitlines()[1:]), "label", "integer"),
    (SQUARE_CSV.encode("utf-16"), "candidates.file", "not UTF-8"),
    (b"x,y,nx,ny\n1,2,\xe9,0\n", "candidates.file", "not UTF-8"),
    ("x,y,nx,ny\n1,2,\x00,0\n", "nx", "not a number"),
])
def test_bad_csvs_are_refused_naming_file_and_column(tmp_path, capsys, csv, field, needle):
    line = run_refused(tmp_path, capsys, BASE, "cands.csv", f": {field}: ", needle, csv=csv)
    if field in ("x", "nx", "ny", "label"):
        assert "line " in line


def test_integer_labels_are_kept(tmp_path):
    csv = "x,y,nx,ny,label\n" + "\n".join(r + f",{k - 1}" for k, r in enumerate(SQUARE_CSV.splitlines()[1:]))
    c = load_config(write(tmp_path, csv=csv)).problem.candidates
    assert c.labels.tolist() == [-1, 0, 1, 2, 3, 4]


# ---------------------------------------------------------------------------------------------
# 3. inward normals


def _mesh_config(path: Path, extra: str = "") -> str:
    return (f'[object]\ntype = "mesh"\nfile = "{path}"\n[sampling]\ncount = 300\n{extra}'
            '[task]\nvertices = [[0, 0, -1, 0, 0, 0]]\n[grasp]\nfingers = 3\nmu = 0.5\n')


@pytest.fixture(scope="module")
def ycb_samples():
    """(name, points, outward normals) of 300 candidates on each YCB mesh, sampled by the config path."""
    from rexfs.config.search import parse_config

    out = []
    for f in YCB:
        cfg = parse_config(__import__("tomllib").loads(_mesh_config(f)), source="ycb.toml", base_dir=f.parent)
        c = cfg.problem.candidates
        out.append((f.stem, c.points, c.normals))
    return out


def test_all_five_ycb_meshes_are_there():
    assert len(YCB) == 5


def _csv(tmp_path, name, pts, nrm, dim=3):
    cols = ["x", "y", "z"][:dim] + ["nx", "ny", "nz"][:dim]
    p = tmp_path / f"{name}.csv"
    p.write_text(",".join(cols) + "\n" + "\n".join(",".join(repr(float(v)) for v in (*a, *b)) for a, b in zip(pts, nrm)))
    return p


def test_ycb_outward_csvs_pass_and_flipped_ones_are_refused(tmp_path, ycb_samples):
    for name, pts, nrm in ycb_samples:
        assert orientation_score(pts, nrm) > 0.5, name
        good = Candidates.from_csv(_csv(tmp_path, name, pts, nrm), default_mu=0.5)
        assert np.allclose(good.normals, nrm, atol=1e-12)
        bad = _csv(tmp_path, name + "_flipped", pts, -nrm)
        with pytest.raises(InputError, match="point into the object") as e:
            Candidates.from_csv(bad, default_mu=0.5)
        assert e.value.source == str(bad) and e.value.field == "normals"
        flipped = Candidates.from_csv(bad, default_mu=0.5, normals="inward")  # told: flipped on load
        assert np.allclose(flipped.normals, nrm, atol=1e-12)
        trusted = Candidates.from_csv(bad, default_mu=0.5, normals="outward")  # told: no check
        assert np.allclose(trusted.normals, -nrm, atol=1e-12)


def _section(mesh: trimesh.Trimesh, count: int = 200):
    """Points and outward normals on the mid-height cross-section of a mesh (its largest outline)."""
    sec = mesh.section(plane_origin=mesh.bounds.mean(axis=0), plane_normal=[0, 0, 1])
    planar, _ = sec.to_2D(normal=[0, 0, 1])
    poly = max(planar.polygons_full, key=lambda p: p.area)
    ring = poly.exterior
    if not ring.is_ccw:
        ring = type(ring)(list(ring.coords)[::-1])
    s = (np.arange(count) + 0.5) / count * ring.length
    pts = np.array([ring.interpolate(v).coords[0] for v in s])
    ahead = np.array([ring.interpolate(min(v + 1e-4 * ring.length, ring.length)).coords[0] for v in s])
    d = ahead - pts
    nrm = np.column_stack([d[:, 1], -d[:, 0]])  # ccw: outward is the direction rotated by -90 degrees
    return pts, nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


def test_ycb_cross_section_outlines_pass_and_flipped_ones_are_refused(tmp_path):
    for f in YCB:
        pts, nrm = _section(trimesh.load(f, force="mesh"))
        Candidates.from_csv(_csv(tmp_path, f.stem, pts, nrm, dim=2), default_mu=0.5)
        with pytest.raises(InputError, match="point into the object"):
            Candidates.from_csv(_csv(tmp_path, f.stem + "_flipped", pts, -nrm, dim=2), default_mu=0.5)


def test_flipped_csv_through_the_cli_exits_2_and_inward_flips_it(tmp_path, capsys):
    flipped = "x,y,nx,ny\n" + "\n".join(
        ",".join(v if k < 2 else str(-float(v)) for k, v in enumerate(r.split(",")))
        for r in SQUARE_CSV.splitlines()[1:])
    run_refused(tmp_path, capsys, BASE, "cands.csv", "point into the object", 'normals = "inward"', csv=flipped)
    told = BASE.replace('file = "cands.csv"', 'file = "cands.csv"\nnormals = "inward"')
    a = load_config(write(tmp_path, told, flipped)).problem.candidates
    b = load_config(write(tmp_path, BASE, SQUARE_CSV)).problem.candidates
    assert np.allclose(a.normals, b.normals)
    assert rexfs.solve(load_config(write(tmp_path, told, flipped)).problem).rho == pytest.approx(
        rexfs.solve(load_config(write(tmp_path, BASE, SQUARE_CSV)).problem).rho)


def test_inverted_mesh_is_refused_unless_told(tmp_path, capsys):
    from rexfs.config.search import parse_config
    import tomllib

    for f in YCB[:2]:
        m = trimesh.load(f, force="mesh")
        m.invert()
        inv = tmp_path / f"{f.stem}_inverted.obj"
        m.export(inv)
        cfg = tmp_path / "mesh.toml"
        cfg.write_text(_mesh_config(inv))
        refused(capsys, ["run", str(cfg), "--out", str(tmp_path / "o")], "mesh.toml", "object.file", "wound inward",
                out=tmp_path / "o")
        told = parse_config(tomllib.loads(_mesh_config(inv, "[candidates]\nnormals = \"inward\"\n")),
                            source="t.toml", base_dir=tmp_path).problem.candidates
        assert orientation_score(told.points, told.normals) > 0.5


def test_inward_normals_for_a_primitive_are_refused(tmp_path, capsys):
    cfg = ('[object]\ntype = "paper_case1"\n[candidates]\nnormals = "inward"\n[task]\ntype = "paper_planar"\n'
           '[grasp]\nfingers = 2\nmu = 0.3\n')
    run_refused(tmp_path, capsys, cfg, "candidates.normals")
    run_refused(tmp_path, capsys, cfg.replace('"inward"', '"sideways"'), "candidates.normals")


def test_candidates_on_one_flat_face_are_undecided_and_pass(tmp_path):
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(size=(50, 2)), np.zeros(50)])
    nrm = np.tile([0.0, 0.0, -1.0], (50, 1))
    assert orientation_score(pts, nrm) == 0.0
    assert Candidates.from_csv(_csv(tmp_path, "face", pts, nrm), default_mu=0.3).n == 50


# ---------------------------------------------------------------------------------------------
# 4. wrong-kind files


def _sweep(tmp_path):
    write(tmp_path)
    s = tmp_path / "x.sweep.toml"
    s.write_text('base = "case.toml"\n[grid]\n"grasp.mu" = [0.3, 0.5]\n')
    return s


def test_run_on_a_sweep_file_says_use_sweep(tmp_path, capsys):
    s = _sweep(tmp_path)
    refused(capsys, ["run", str(s), "--out", str(tmp_path / "o")], "x.sweep.toml", "use rexfs sweep",
            out=tmp_path / "o")
    refused(capsys, ["run", str(s), str(tmp_path / "case.toml"), "--out", str(tmp_path / "o")], "use rexfs sweep",
            out=tmp_path / "o")


def test_sweep_on_a_config_says_use_run(tmp_path, capsys):
    cfg = write(tmp_path)
    refused(capsys, ["sweep", str(cfg), "--out", str(tmp_path / "o")], "case.toml", "use rexfs run",
            out=tmp_path / "o")


def test_run_on_a_folder_runs_the_configs_and_skips_the_sweeps(tmp_path, capsys):
    _sweep(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    cap = capsys.readouterr()
    assert "skipped 1 sweep file" in cap.err
    assert len(list(out.glob("*/result.json"))) == 1


def test_the_readme_folder_example_skips_its_sweeps(capsys):
    from rexfs.experiments.runner import specs_from_configs

    specs = specs_from_configs([ROOT / "configs" / "paper"])
    assert sorted(s.name for s in specs) == ["case2d", "prism"]
    assert "skipped 4 sweep file(s)" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# 5. closure jobs (URDFs: tests/robots/test_chain.py)


CLOSURE = 'job = "closure"\n[closure]\nshape = "sphere"\ncontacts = 3\nmu = {mu}\n'


@pytest.mark.parametrize("mu", ["0", "0.0", "-0.5", "nan", "inf"])
def test_closure_mu_must_be_positive_and_finite(tmp_path, capsys, mu):
    cfg = tmp_path / "closure.toml"
    cfg.write_text(CLOSURE.format(mu=mu))
    refused(capsys, ["run", str(cfg), "--out", str(tmp_path / "o")], "closure.toml", "closure.mu",
            out=tmp_path / "o")


@pytest.mark.parametrize("extra,field", [("cone_edges = 100000000", "closure.cone_edges"),
                                         ("cone_edges = 2", "closure.cone_edges"),
                                         ("", "closure.contacts")])
def test_closure_sizes_are_bounded(tmp_path, capsys, extra, field):
    cfg = tmp_path / "closure.toml"
    text = CLOSURE.format(mu=0.5) + extra + "\n"
    cfg.write_text(text if extra else text.replace("contacts = 3", "contacts = 100000"))
    refused(capsys, ["run", str(cfg), "--out", str(tmp_path / "o")], field, out=tmp_path / "o")


# ---------------------------------------------------------------------------------------------
# 6. report


def test_report_on_a_missing_folder_exits_2_and_creates_nothing(tmp_path, capsys):
    missing = tmp_path / "nope"
    refused(capsys, ["report", str(missing)], "nope", "no such folder", out=missing)
    f = tmp_path / "file.txt"
    f.write_text("x")
    refused(capsys, ["report", str(f)], "not a folder")


# ---------------------------------------------------------------------------------------------
# 7. the Python API


@pytest.fixture
def problem():
    pts = np.array([[-1, 0], [1, 0], [0, 1], [0, -1], [1, 0.5], [-1, -0.5]], float)
    nrm = np.array([[-1, 0], [1, 0], [0, 1], [0, -1], [1, 0], [-1, 0]], float)
    W = ws.from_vertices([[0.1, 0.0, 0.02], [-0.1, 0.0, -0.02], [0.0, -0.2, 0.0]])
    return GraspProblem(Candidates(pts, nrm, 0.3), W, 3)


@pytest.mark.parametrize("kwargs,exc,needle", [
    ({"tol": -1}, InputError, "tol"), ({"tol": 10}, InputError, "tol"), ({"tol": float("nan")}, InputError, "tol"),
    ({"tol": "1e-6"}, TypeError, "tol"), ({"top": 0}, InputError, "top"), ({"top": "3"}, TypeError, "top"),
    ({"top": 2.0}, TypeError, "top"), ({"top": 2, "method": "paper"}, InputError, "top"),
    ({"method": "quantum"}, InputError, "method"), ({"method": None}, TypeError, "method"),
    ({"criterion": "min"}, InputError, "criterion"), ({"jobs": 0}, InputError, "jobs"),
])
def test_solve_validates_its_arguments(problem, kwargs, exc, needle):
    with pytest.raises(exc, match=needle):
        rexfs.solve(problem, **kwargs)


@pytest.mark.parametrize("bad", [None, [1, 2, 3], "problem"])
def test_solve_needs_a_problem(bad):
    with pytest.raises(TypeError, match="GraspProblem"):
        rexfs.solve(bad)


@pytest.mark.parametrize("contacts,exc,needle", [
    ([1, 1, 2], InputError, "distinct"), ([0, 1, 99], InputError, "distinct"), ([-1, 0, 1], InputError, "distinct"),
    ([0, 1], InputError, "expected 3"), ("abc", TypeError, "contacts"), (None, TypeError, "contacts"),
    ([0, 1, 2.5], TypeError, "integer"), ([0, 1, True], TypeError, "integer"), (5, TypeError, "contacts"),
])
def test_evaluate_validates_contacts(problem, contacts, exc, needle):
    with pytest.raises(exc, match=needle):
        rexfs.evaluate(problem, contacts)


def test_evaluate_accepts_numpy_indices(problem):
    assert rexfs.evaluate(problem, np.array([0, 1, 2])).contacts == (0, 1, 2)


def test_grasp_problem_checks_types(problem):
    c, W = problem.candidates, problem.wrench_set
    with pytest.raises(TypeError, match="candidates must be a Candidates"):
        GraspProblem([[0, 0]], W, 2)
    with pytest.raises(TypeError, match="wrench_set"):
        GraspProblem(c, "abc", 2)
    with pytest.raises(TypeError, match="fingers must be an integer"):
        GraspProblem(c, W, fingers=2.5)
    with pytest.raises(TypeError, match="fingers"):
        GraspProblem(c, W, fingers="2")
    with pytest.raises(TypeError, match="contact"):
        GraspProblem(c, W, 2, "point")
    with pytest.raises(InputError, match="fingers"):
        GraspProblem(c, W, 0)
    assert GraspProblem(c, W, np.int64(2)).fingers == 2


@pytest.mark.parametrize("points,normals,mu,labels,exc,needle", [
    (np.zeros((3, 4)), np.ones((3, 4)), 0.3, None, InputError, "points"),
    (np.zeros((3, 2)), np.ones((2, 2)), 0.3, None, InputError, "normals"),
    ([[0, np.nan]], [[1, 0]], 0.3, None, InputError, "non-finite"),
    ([[0, 1e300]], [[1, 0]], 0.3, None, InputError, "limit"),
    ([[0, 0]], [[0, 0]], 0.3, None, InputError, "zero normal"),
    ([[0, 0]], [[1, 0]], [0.3, 0.4], None, InputError, "mu"),
    ([[0, 0]], [[1, 0]], np.nan, None, InputError, "mu"),
    ([[0, 0]], [[1, 0]], 0.3, [0.5], InputError, "labels"),
    ("abc", [[1, 0]], 0.3, None, TypeError, "points"),
    ([[0, 0]], None, 0.3, None, TypeError, "normals"),
    ([[0, 0]], [[1, 0]], "x", None, TypeError, "mu"),
    ([[0, "a"]], [[1, 0]], 0.3, None, TypeError, "points"),
])
def test_candidates_validate_shapes_and_values(points, normals, mu, labels, exc, needle):
    with pytest.raises(exc, match=needle):
        Candidates(points, normals, mu, labels)


def test_wrench_set_and_contact_model_validate():
    with pytest.raises(InputError, match="limit"):
        ws.from_vertices([[1e300, 0, 0]])
    with pytest.raises(InputError, match="task.origin"):
        ws.WrenchSet([[1, 0, 0]], [0, 0, 0])
    with pytest.raises(TypeError):
        ws.WrenchSet([["a", 0, 0]], [0, 0])
    with pytest.raises(InputError, match="cone_edges"):
        ContactModel("point", 0.0, 100_000_000)
    with pytest.raises(TypeError, match="edges"):
        ContactModel("point", 0.0, 16.5)
    with pytest.raises(InputError, match="torsional_mu"):
        ContactModel("soft", -1.0)


# ---------------------------------------------------------------------------------------------
# the top level of the CLI


def test_an_unexpected_exception_is_one_line_and_exit_70(tmp_path, capsys, monkeypatch):
    import rexfs.cli as cli

    def boom(args):
        raise RuntimeError("something\nbroke")

    monkeypatch.setattr(cli, "cmd_report", boom)
    monkeypatch.delenv("REXFS_TRACEBACK", raising=False)
    assert INTERNAL == 70
    assert main(["report", str(tmp_path)]) == INTERNAL
    cap = capsys.readouterr()
    assert cap.err.strip().splitlines() == [cap.err.strip()]
    assert cap.err.startswith("rexfs: internal error: RuntimeError: something broke")
    assert "Traceback" not in cap.err


def test_usage_errors_return_instead_of_raising(capsys):
    assert main(["run"]) == 2
    assert main(["--version"]) == 0
    capsys.readouterr()


def test_a_readable_result_folder_is_still_reported(tmp_path, capsys):
    cfg = write(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 0
    assert main(["report", str(out)]) == 0
    assert json.loads((out / "result.json").read_text())["status"] == "optimal"
    capsys.readouterr()


def test_an_unprintable_field_name_stays_one_line(tmp_path, capsys):
    """A key with a record separator (str.splitlines splits at it) is escaped in the one-line error."""
    from rexfs.cli import main

    cfg = tmp_path / "case.toml"
    cfg.write_text('[name]\n"\\u001e" = 1e+16\n[grasp]\nfingers = 2\nmu = 0.5\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "name.\\x1e: magnitude" in err
