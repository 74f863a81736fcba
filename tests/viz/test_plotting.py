"""Smoke tests for rexfs.viz.plots: PNGs are written atomically, decode, and show the contacts."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from matplotlib.image import imread

from rexfs.problem.candidates import Candidates
from rexfs.viz.plots import plot_grasp, plot_scaling, plot_table_trend

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _square():
    """Candidates on the edges of the square [0, 2]^2 with outward normals."""
    pts, nrm = [], []
    for t in np.linspace(0.25, 1.75, 4):
        pts += [[t, 0.0], [2.0, t], [t, 2.0], [0.0, t]]
        nrm += [[0, -1], [1, 0], [0, 1], [-1, 0]]
    outline = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], dtype=float)
    return Candidates(np.array(pts), np.array(nrm, dtype=float), 0.5), outline


def _box():
    mesh = trimesh.creation.box(extents=[2.0, 1.0, 0.6])
    rng = np.random.default_rng(0)
    pts, nrm = [], []
    half = np.array([1.0, 0.5, 0.3])
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = rng.uniform(-half, half, size=(30, 3))
            p[:, axis] = sign * half[axis]
            n = np.zeros((30, 3))
            n[:, axis] = sign
            pts.append(p)
            nrm.append(n)
    return Candidates(np.vstack(pts), np.vstack(nrm), 0.4), mesh


def _check_png(path, *, want_red=True):
    assert path.is_file()
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert len(data) > 5000
    img = imread(path)
    assert img.ndim == 3 and img.shape[2] in (3, 4)
    rgb = img[..., :3]
    q = (rgb.reshape(-1, 3) * 255).round().astype(np.int64)
    colours = np.unique(q[:, 0] * 65536 + q[:, 1] * 256 + q[:, 2])
    assert len(colours) > 10
    if want_red:
        red = (rgb[..., 0] > 0.85) & (rgb[..., 1] < 0.2) & (rgb[..., 2] < 0.2)
        assert red.sum() > 20, "no red contact marker found"
    # no temporary files left next to the picture
    assert [p.name for p in path.parent.iterdir() if p.name.startswith(".")] == []


def test_plot_grasp_2d(tmp_path):
    cand, outline = _square()
    contacts = [0, 6, 11]
    forces = -cand.normals[contacts] * np.array([[1.0], [0.5], [0.8]])
    out = plot_grasp(tmp_path / "g2.png", cand, contacts, outline=outline, forces=forces,
                     title="square", rho=0.6883)
    assert out == tmp_path / "g2.png"
    _check_png(out)


def test_plot_grasp_2d_minimal(tmp_path):
    cand, _ = _square()
    out = plot_grasp(tmp_path / "sub" / "g.png", cand, np.array([1, 3]))  # creates the folder
    _check_png(out)


def test_plot_grasp_3d(tmp_path):
    cand, mesh = _box()
    contacts = [int(np.argmax(cand.points[:, 0])), int(np.argmin(cand.points[:, 0])),
                int(np.argmax(cand.points[:, 2]))]
    forces = -cand.normals[contacts]
    out = plot_grasp(tmp_path / "g3.png", cand, contacts, mesh=mesh, forces=forces,
                     title="box", rho=0.41)
    _check_png(out)


def test_plot_grasp_3d_big_mesh_is_decimated(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=4)  # 5120 faces > 4000
    pts, fi = trimesh.sample.sample_surface(mesh, 500, seed=0)
    cand = Candidates(pts, mesh.face_normals[fi], 0.3)
    out = plot_grasp(tmp_path / "big.png", cand, [0, 1, 2], mesh=mesh)
    _check_png(out)


def test_plot_grasp_overwrites_existing(tmp_path):
    cand, outline = _square()
    target = tmp_path / "g.png"
    target.write_bytes(b"old")
    plot_grasp(target, cand, [0, 1], outline=outline)
    _check_png(target)


@pytest.mark.parametrize("contacts", [[0, 99], [-1], [0.5]])
def test_bad_contacts_leave_no_file(tmp_path, contacts):
    cand, outline = _square()
    with pytest.raises((IndexError, ValueError)):
        plot_grasp(tmp_path / "bad.png", cand, contacts, outline=outline)
    assert list(tmp_path.iterdir()) == []


def test_bad_forces_shape_leaves_no_file(tmp_path):
    cand, mesh = _box()
    with pytest.raises(ValueError):
        plot_grasp(tmp_path / "bad.png", cand, [0, 1], mesh=mesh, forces=np.zeros((3, 3)))
    assert list(tmp_path.iterdir()) == []


def test_failing_render_keeps_old_file(tmp_path, monkeypatch):
    import matplotlib.figure

    cand, outline = _square()
    target = tmp_path / "g.png"
    target.write_bytes(b"old")

    def boom(self, *a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", boom)
    with pytest.raises(RuntimeError):
        plot_grasp(target, cand, [0, 1], outline=outline)
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.png"]


def test_plot_table_trend(tmp_path):
    table = [dict(mu=m, fingers=k, rho=m / (1 + m) * (k - 1)) for m in (0.1, 0.3, 0.5, 1.0) for k in (2, 3)]
    table.append(dict(mu=0.7, fingers=2, rho=None))  # skipped, not an error
    out = plot_table_trend(tmp_path / "trend.png", table, x="mu", y="rho", series="fingers",
                           title="rho vs mu")
    _check_png(out, want_red=False)
    out = plot_table_trend(tmp_path / "trend_log.png", table, x="mu", y="rho", series="fingers", logy=True)
    _check_png(out, want_red=False)


def test_plot_table_trend_unknown_column(tmp_path):
    with pytest.raises(ValueError):
        plot_table_trend(tmp_path / "t.png", [dict(a=1, b=2, s=0)], x="a", y="nope", series="s")
    assert list(tmp_path.iterdir()) == []


def test_plot_scaling(tmp_path):
    rows = [dict(n=n, t_lp=1e-3 * n, t_soc=1e-4 * n ** 1.5) for n in (10, 100, 1000, 10000)]
    out = plot_scaling(tmp_path / "scaling.png", rows, x="n", ys={"LP": "t_lp", "SOC": "t_soc"},
                       title="scaling")
    _check_png(out, want_red=False)
    out = plot_scaling(tmp_path / "scaling2.png", rows, x="n", ys={"LP": "t_lp"}, logy=False, logx=True)
    _check_png(out, want_red=False)
