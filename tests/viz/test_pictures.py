"""The pictures a reader trusts: legends, axis labels with units, rho with its
unit, every rank of a --top K run, polished contacts that are not called candidates, report lines
that never join different configurations, labels inside the figure and clear of the ticks.

Each test inspects the matplotlib Figure a plot function renders (captured where it is saved)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

from rexfs.cli import main
from rexfs.jobs import search as search_job
from rexfs.problem.candidates import Candidates
from rexfs.viz import plots, robot
from rexfs.viz.plots import (SI, plot_contacts, plot_grasp, plot_polished, plot_scaling, plot_table_trend,
                             plot_top_grasps, series_rows)

ROOT = Path(__file__).resolve().parents[2]
UNIT = re.compile(r"\((m|length unit|s|count|force unit|N)\)$")


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions render, in order, instead of their PNGs."""
    figs = []

    def keep(fig, path):
        fig.canvas.draw()
        fig.saved_as = Path(path).name  # a run draws several pictures (grasp.png, gap.png, ...)
        figs.append(fig)
        return Path(path)

    monkeypatch.setattr(plots, "_save_atomic", keep)
    monkeypatch.setattr(robot, "_save_atomic", keep)
    return figs


def _box(extents=(2.0, 1.0, 0.6), n=30):
    mesh = trimesh.creation.box(extents=extents)
    rng = np.random.default_rng(0)
    half = np.asarray(extents) / 2
    pts, nrm = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = rng.uniform(-half, half, size=(n, 3))
            p[:, axis] = sign * half[axis]
            q = np.zeros((n, 3))
            q[:, axis] = sign
            pts.append(p)
            nrm.append(q)
    return Candidates(np.vstack(pts), np.vstack(nrm), 0.4), mesh


def _three(cand):
    """Three contacts on three faces (+x, -x, +z) and forces into the object."""
    c = [int(np.argmax(cand.points[:, 0])), int(np.argmin(cand.points[:, 0])), int(np.argmax(cand.points[:, 2]))]
    return c, -cand.normals[c]


def _legend_texts(fig):
    legends = list(fig.legends) + [a.get_legend() for a in fig.axes if a.get_legend() is not None]
    return [t.get_text() for leg in legends for t in leg.get_texts()]


def _texts(fig):
    return [t.get_text() for ax in fig.axes for t in ax.texts] + [c.get_text() for ax in fig.axes
                                                                  for c in ax.get_children()
                                                                  if hasattr(c, "get_text") and c not in ax.texts]


def _is_3d(ax):
    return ax.name == "3d"


def _inside(fig, artist):
    bb = artist.get_window_extent(fig.canvas.get_renderer())
    return bb.x0 >= 0 and bb.y0 >= 0 and bb.x1 <= fig.bbox.width and bb.y1 <= fig.bbox.height


def test_3d_grasp_has_a_legend_and_axes_in_length_units(figures, tmp_path):
    cand, mesh = _box()
    contacts, forces = _three(cand)
    plot_grasp(tmp_path / "g.png", cand, contacts, mesh=mesh, forces=forces, title="box", rho=0.41)
    fig, = figures
    legend = " | ".join(_legend_texts(fig))
    for entry in ("object", f"candidates ({cand.n})", "friction cones", "forces", "contacts (3)"):
        assert entry in legend
    assert "longest 1 force unit" in legend  # the force arrows' scale, with its unit
    persp, top = fig.axes
    assert _is_3d(persp) and not _is_3d(top)
    assert [persp.get_xlabel(), persp.get_ylabel(), persp.get_zlabel()] == [
        "x (length unit)", "y (length unit)", "z (length unit)"]
    assert [top.get_xlabel(), top.get_ylabel()] == ["x (length unit)", "y (length unit)"]
    assert "rho = 0.41 (force unit)" in fig.get_suptitle()


def test_si_units_label_metres_and_newtons(figures, tmp_path):
    cand, mesh = _box()
    contacts, forces = _three(cand)
    plot_grasp(tmp_path / "g.png", cand, contacts, mesh=mesh, forces=forces, rho=2.5, units=SI)
    fig, = figures
    assert fig.axes[0].get_zlabel() == "z (m)" and fig.axes[1].get_xlabel() == "x (m)"
    assert "rho = 2.5 N" in fig.get_suptitle()


def test_2d_grasp_axes_and_rho_carry_units(figures, tmp_path):
    pts = np.array([[0, -1], [1, 0], [0, 1], [-1, 0]], float)
    cand = Candidates(pts, pts.copy(), 0.5)
    plot_grasp(tmp_path / "g.png", cand, [0, 1, 2], outline=[[-1, -1], [1, -1], [1, 1], [-1, 1]],
               forces=-pts[:3], rho=0.7)
    fig, = figures
    ax, = fig.axes
    assert UNIT.search(ax.get_xlabel()) and UNIT.search(ax.get_ylabel())
    assert "rho = 0.7 (force unit)" in fig.get_suptitle()
    assert "contacts (3)" in _legend_texts(fig)


def test_3d_ticks_are_few(figures, tmp_path):
    cand, mesh = _box(extents=(7.3, 2.9, 1.1))
    plot_grasp(tmp_path / "g.png", cand, _three(cand)[0], mesh=mesh)
    persp = figures[0].axes[0]
    for axis in (persp.xaxis, persp.yaxis, persp.zaxis):
        assert len(axis.get_major_locator()()) <= 6


def test_tall_mesh_keeps_its_axis_labels_inside_the_figure(figures, tmp_path):
    mesh = trimesh.creation.cylinder(radius=0.3, height=6.0, sections=24)
    pts, fi = trimesh.sample.sample_surface(mesh, 200, seed=0)
    cand = Candidates(pts, mesh.face_normals[fi], 0.5)
    plot_grasp(tmp_path / "g.png", cand, [0, 1, 2], mesh=mesh, title="tall")
    fig, = figures
    persp, top = fig.axes
    for label in (persp.xaxis.label, persp.yaxis.label, persp.zaxis.label, top.xaxis.label, top.yaxis.label):
        assert _inside(fig, label), label.get_text()


def test_top_view_is_not_tiny(figures, tmp_path):
    cand, mesh = _box(extents=(2.0, 2.0, 0.4))
    plot_grasp(tmp_path / "g.png", cand, _three(cand)[0], mesh=mesh)
    fig, = figures
    top = fig.axes[1]
    assert not _is_3d(top)  # an orthographic x-y picture, not a 3D box seen from above at its own small scale
    bb = top.get_window_extent(fig.canvas.get_renderer())
    assert bb.width * bb.height >= 0.2 * fig.bbox.width * fig.bbox.height


@pytest.mark.parametrize("dim", [2, 3])
def test_top_k_draws_every_rank(figures, tmp_path, dim):
    if dim == 3:
        cand, mesh = _box()
        geo = {"mesh": mesh}
    else:
        t = np.linspace(-0.8, 0.8, 5)
        pts = np.vstack([np.column_stack([t, -np.ones(5)]), np.column_stack([np.ones(5), t]),
                         np.column_stack([t, np.ones(5)])])
        nrm = np.vstack([[[0, -1]] * 5, [[1, 0]] * 5, [[0, 1]] * 5]).astype(float)
        cand, geo = Candidates(pts, nrm, 0.5), {"outline": [[-1, -1], [1, -1], [1, 1], [-1, 1]]}
    ranked = [([0, 5 + k, 10 + k], -cand.normals[[0, 5 + k, 10 + k]], 0.5 + 0.1 * k) for k in range(3)]
    plot_top_grasps(tmp_path / "g.png", cand, ranked, title="top 3", **geo)
    fig, = figures
    assert len(fig.axes) == 3 * (2 if dim == 3 else 1)  # 3D: a perspective and a top view per rank
    titles = " | ".join(ax.get_title() for ax in fig.axes)
    for k in range(3):
        assert f"rank {k + 1}: rho = {0.5 + 0.1 * k:.4g} (force unit)" in titles
    labels = {t for t in _texts(fig) if re.fullmatch(r"\d+:#\d+", t)}
    assert {f"{j}:#{c}" for c, *_ in ranked for j, c in enumerate(c)} <= labels


def test_search_top_3_grasp_png_draws_three_ranks(figures, tmp_path):
    assert main(["run", str(ROOT / "configs" / "example_case1.toml"), "--top", "3", "--out", str(tmp_path / "r"),
                 "--quiet"]) == 0
    fig, = [f for f in figures if f.saved_as == "grasp.png"]
    titles = [ax.get_title() for ax in fig.axes]
    assert len(titles) == 3 and all(t.startswith(f"rank {k + 1}: rho = ") for k, t in enumerate(titles))


def test_polished_contacts_are_not_labelled_as_candidates(figures, tmp_path):
    cand, mesh = _box()
    contacts, forces = _three(cand)
    moved = cand.points[contacts] + 0.05 * np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    plot_polished(tmp_path / "r.png", cand, contacts, moved, forces, 0.3, rho_discrete=0.35, mesh=mesh)
    fig, = figures
    labels = _texts(fig)
    assert {"p1", "p2", "p3"} <= set(labels)
    indices = [int(t[1:]) for t in labels if re.fullmatch(r"#\d+", t)]
    assert sorted(set(indices)) == sorted(contacts) and max(indices) < cand.n
    legend = " | ".join(_legend_texts(fig))
    assert "polished contacts p1..p3" in legend and "discrete optimum" in legend
    assert "polished rho = 0.3 (force unit); discrete optimum rho = 0.35 (force unit)" in fig.get_suptitle()


def test_refined_png_of_the_paper_prism_claims_no_candidate_beyond_n(figures, tmp_path):
    assert main(["run", str(ROOT / "configs" / "paper_prism3d_refined.toml"), "--out", str(tmp_path / "r"),
                 "--quiet"]) == 0
    grasp, refined = [f for f in figures if f.saved_as != "gap.png"]
    n = 105
    claimed = [int(m) for t in _texts(refined) for m in re.findall(r"#(\d+)", t)]
    assert claimed and max(claimed) < n
    assert sum(bool(re.fullmatch(r"p\d", t)) for t in _texts(refined)) == 2 * 3  # perspective + top view


def test_closure_contacts_are_not_called_candidates(figures, tmp_path):
    pts = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 0, 1.0]])
    plot_contacts(tmp_path / "c.png", pts, pts, 0.5, forces=-pts, forces_label="contact forces, zero net wrench",
                  mesh=trimesh.creation.icosphere(2), units=SI)
    fig, = figures
    legend = " | ".join(_legend_texts(fig))
    assert "candidates" not in legend and "contact forces, zero net wrench (longest 1 N)" in legend
    assert fig.axes[0].get_xlabel() == "x (m)"


def _rows():
    """rho against mu for two objects, two finger counts: the zig-zag case of a shared series key."""
    return [{"status": "optimal", "method": "fast", "candidates": 56 if obj == "paper_case1" else 86,
             "fingers": k, "mu": mu, "rho": (1.0 if obj == "paper_case1" else 0.5) * k / (1 + mu), "socp": 10,
             "lp": 5, "wall_s": 0.1 * k, "field:object.type": obj, "field:grasp.mu": mu, "field:grasp.fingers": k}
            for obj in ("paper_case1", "paper_case2") for k in (2, 3) for mu in (0.1, 0.3, 0.5)]


def test_series_rows_splits_by_a_varying_field_and_not_by_the_one_along_x():
    rows = series_rows(_rows(), lambda r: f"{r['fingers']} fingers", "mu")
    assert {r["series"] for r in rows} == {f"{k} fingers, object.type = {o}" for k in (2, 3)
                                           for o in ("paper_case1", "paper_case2")}
    # the object sets the candidates: along candidates the objects form the line, mu splits it
    rows = series_rows(_rows(), lambda r: f"{r['fingers']} fingers", "candidates")
    assert {r["series"] for r in rows} == {f"{k} fingers, grasp.mu = {m}" for k in (2, 3) for m in (0.1, 0.3, 0.5)}


def test_report_rho_vs_mu_has_one_monotone_line_per_object(figures, tmp_path):
    search_job.plots(tmp_path, _rows())
    rho = next(f for f in figures if "rho against mu" in f.axes[0].get_title())
    ax = rho.axes[0]
    lines = [ln for ln in ax.get_lines() if len(ln.get_xdata())]
    assert len(lines) == 4
    for ln in lines:  # no zig-zag: x strictly increasing, one point per mu
        assert np.all(np.diff(ln.get_xdata()) > 0)
    assert ax.get_ylabel() == "rho (force unit)" and "mu" in ax.get_xlabel()
    for f in figures:
        assert UNIT.search(f.axes[0].get_ylabel()), f.axes[0].get_ylabel()


def test_scaling_and_trend_plots_have_y_labels(figures, tmp_path):
    rows = [{"n": n, "fast m=3": 0.01 * n, "paper m=3": 0.1 * n} for n in (10, 100, 1000)]
    plot_scaling(tmp_path / "s.png", rows, x="n", ys={"fast m=3": "fast m=3", "paper m=3": "paper m=3"},
                 xlabel="candidates n", ylabel="wall time (s)", logx=True)
    plot_scaling(tmp_path / "s2.png", rows, x="n", ys={"fast": "fast m=3", "paper": "paper m=3"})
    plot_table_trend(tmp_path / "t.png", rows, x="n", y="fast m=3", series="paper m=3")
    assert [f.axes[0].get_ylabel() for f in figures] == ["wall time (s)", "fast, paper", "fast m=3"]


def test_bench_search_script_labels_its_y_axis():
    src = (ROOT / "scripts" / "bench_search.py").read_text()
    call = src[src.index('plot_scaling(out / "bench_search.png"'):]
    assert 'ylabel="wall time (s)"' in call[:call.index(")\n")]


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def _label_clear_of_ticks(fig, axis):
    r = fig.canvas.get_renderer()
    label = axis.label.get_window_extent(r)
    lo, hi = sorted(axis.get_view_interval())
    ticks = [t.label1.get_window_extent(r) for t in axis.get_major_ticks() if t.label1.get_visible()
             and t.label1.get_text() and lo <= t.get_loc() <= hi]
    return not any(_overlap(label, t) for t in ticks)


def test_reach_map_axis_labels_clear_of_ticks_and_inside(figures, tmp_path):
    rng = np.random.default_rng(1)
    T = rng.uniform([0.5, -0.3, 0.1], [1.1, 0.3, 0.7], size=(40, 3))
    out = np.where(T[:, 0] < 0.8, "reachable", "unreachable")
    robot.plot_reach_map(tmp_path / "m.png", T, out, rng.integers(1, 7, 40), title="map")
    fig, = figures
    ax3, hist = fig.axes
    assert [ax3.get_xlabel(), ax3.get_ylabel(), ax3.get_zlabel()] == ["x (m)", "y (m)", "z (m)"]
    for axis in (ax3.xaxis, ax3.yaxis, ax3.zaxis):
        assert _label_clear_of_ticks(fig, axis), axis.label.get_text()
        assert _inside(fig, axis.label)
    r = fig.canvas.get_renderer()
    # "z (m)" well clear of the histogram's labels (0.4 inch), not touching "reachable targets"
    assert ax3.zaxis.label.get_window_extent(r).x1 + 0.4 * fig.dpi <= hist.get_tightbbox(r).x0
    assert hist.get_xlabel() and hist.get_ylabel()


def test_posture_axes_in_metres_with_titled_views(figures, tmp_path):
    from rexfs.robots import builtin_robot

    chain = builtin_robot()
    angles = dict.fromkeys(chain.actuated, 0.1)
    robot.plot_posture(tmp_path / "p.png", chain, [(angles, "posture", "0.2")], targets=np.array([[0.5, 0, 0.4]]),
                       zoom=(np.array([0.5, 0, 0.4]), 0.1))
    fig, = figures
    for ax in fig.axes:
        assert [ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()] == ["x (m)", "y (m)", "z (m)"]
        assert ax.get_title()
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            assert _label_clear_of_ticks(fig, axis), axis.label.get_text()
    assert "close-up" in fig.axes[1].get_title()
