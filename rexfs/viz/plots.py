"""PNG pictures of grasps and of result tables.

Everything renders through :class:`matplotlib.figure.Figure` with an Agg canvas: no pyplot, no
global state, no display needed. Every function writes its PNG atomically (a temporary file in the
target folder, then :func:`os.replace`), so a failing call never leaves a half-written picture, and
input is checked before anything is written.

Conventions follow :mod:`rexfs.problem.candidates`: normals are *outward*; contact forces push *into* the
object, so friction cones open around the inward normal ``-n`` with half-angle ``atan(mu)`` and a
force arrow ends (head) at its contact point with its tail outside the object.

Every axis is labelled with its unit and rho is printed with its own (:class:`Units`: the config's
"length unit" / "force unit" unless the caller knows them, e.g. metres and newtons for robots and
closure shapes). A grasp figure has a legend (object, candidates, cones, normals, forces with the
longest one's magnitude, contacts); 3D grasps show a perspective beside an orthographic top view.
"""

from __future__ import annotations

import math
import os
import secrets
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from matplotlib.ticker import MaxNLocator

from ..spatial import tangent_frame

__all__ = ["Units", "SI", "plot_grasp", "grasp_figure", "plot_contacts", "plot_top_grasps", "top_grasps_figure",
           "plot_polished", "save_png", "series_rows", "plot_table_trend", "plot_scaling"]

CONTACT_COLOR = "#ff0000"
CONE_COLOR = "#2ca02c"
FORCE_COLOR = "#1f3fff"
CANDIDATE_COLOR = "#555555"
NORMAL_COLOR = "#1a5e1a"
OBJECT_FACE = "#d3d3d3"
OBJECT_EDGE = "#707070"

WORST_FORCES = "forces at the worst W_R vertex"

MAX_MESH_FACES = 4000
MAX_DRAWN_CANDIDATES = 3000
CONE_SEGMENTS = 16


# --------------------------------------------------------------------------------------------- #
# helpers
# --------------------------------------------------------------------------------------------- #

def _new_figure(figsize, dpi=100, layout=None) -> Figure:
    fig = Figure(figsize=figsize, dpi=dpi, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def _save_atomic(fig: Figure, path, dpi: float | None = None) -> Path:
    """Render ``fig`` to ``path`` as PNG via a temporary file in the same folder + os.replace; ``dpi``:
    the picture's (None: the figure's own)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # mode honours the umask
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format="png", **({} if dpi is None else {"dpi": dpi}))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def _contact_indices(contacts, n: int) -> np.ndarray:
    idx = np.asarray(contacts if contacts is not None else [])
    if idx.size == 0:
        return np.zeros(0, dtype=int)
    if idx.ndim != 1:
        raise ValueError(f"contacts must be a 1-D sequence of candidate indices, got shape {idx.shape}")
    if idx.dtype == bool or not np.issubdtype(idx.dtype, np.number):
        raise ValueError("contacts must be integer candidate indices")
    if not np.issubdtype(idx.dtype, np.integer):
        if not np.all(np.isfinite(idx)) or not np.all(idx == np.round(idx)):
            raise ValueError("contacts must be integer candidate indices")
    idx = idx.astype(int)
    bad = (idx < 0) | (idx >= n)
    if bad.any():
        raise IndexError(f"contact index {int(idx[np.argmax(bad)])} out of range for {n} candidates")
    return idx


def _forces_array(forces, m: int, d: int):
    if forces is None:
        return None
    f = np.asarray(forces, dtype=float)
    if f.shape != (m, d):
        raise ValueError(f"forces must have shape ({m}, {d}) (one row per contact), got {f.shape}")
    return f


def _default_scale(points: np.ndarray, extra=None) -> float:
    diam = float(np.linalg.norm(np.ptp(points, axis=0))) if len(points) > 1 else 0.0
    if diam <= 1e-12 and extra is not None and len(extra) > 1:
        diam = float(np.linalg.norm(np.ptp(extra, axis=0)))
    return 0.15 * diam if diam > 1e-12 else 1.0


def _force_tails(p: np.ndarray, f: np.ndarray, scale: float, longest: float | None = None):
    """Arrow tails so that each arrow ends at its contact; a force of magnitude ``longest`` (default
    the largest of ``f``) has length ``scale``."""
    norms = np.linalg.norm(f, axis=1)
    ok = np.isfinite(norms) & (norms > 1e-15)
    if not ok.any():
        return ok, p.copy()
    s = scale / (longest or norms[ok].max())
    tails = p.copy()
    tails[ok] = p[ok] - f[ok] * s
    return ok, tails


# --------------------------------------------------------------------------------------------- #
# grasp pictures
# --------------------------------------------------------------------------------------------- #

@dataclass(frozen=True)
class Units:
    """The units the axes and rho are labelled in. The paper objects and most search configs carry
    none (positions in the config's own length unit, W_R in its own force unit; eq. 5 is homogeneous),
    hence the defaults; robots, closure shapes and meshes in metres use :data:`SI`."""

    length: str = "length unit"
    force: str = "force unit"


SI = Units("m", "N")


def _unit(unit: str) -> str:
    """A unit as it follows a number or an axis name: ``N`` bare, a phrase in parentheses."""
    return f"({unit})" if " " in unit else unit


def _axis(name: str, unit: str) -> str:
    return f"{name} ({unit})"


def _rho_text(rho, units: Units) -> str:
    try:
        return f"rho = {float(rho):.4g} {_unit(units.force)}"
    except (TypeError, ValueError):
        return f"rho = {rho}"


@dataclass(frozen=True)
class _Grasp:
    """Contacts to draw: their points, outward normals, mu, one label each, the forces on them (or
    None), the legend entry and the marker colours; ``cones``: draw their friction cones and normals."""

    points: np.ndarray
    normals: np.ndarray
    mu: np.ndarray
    labels: list
    forces: np.ndarray | None
    name: str
    color: str = CONTACT_COLOR
    cones: bool = True
    side: int = 1  # which side of its contact a label goes (+1 / -1), so two grasps' labels do not overlap
    forces_label: str = WORST_FORCES  # what the forces are, for the legend


def _chosen(cand, contacts, forces, forces_label=WORST_FORCES) -> _Grasp:
    """The grasp of candidates ``contacts`` (labelled ``finger:#candidate``), forces checked."""
    idx = _contact_indices(contacts, cand.n)
    return _Grasp(cand.points[idx], cand.normals[idx], cand.mu[idx], [f"{k}:#{i}" for k, i in enumerate(idx)],
                  _forces_array(forces, len(idx), cand.dim), f"contacts ({len(idx)})", forces_label=forces_label)


def _geometry(cand, outline, mesh):
    """The checked 2D outline ((k, 2) vertices) or 3D mesh (vertices, faces), the other one None."""
    if cand.dim == 2:
        if outline is None:
            return None
        poly = np.asarray(outline, dtype=float)
        if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
            raise ValueError(f"outline must be a (k >= 3, 2) array of vertices, got shape {poly.shape}")
        if not np.isfinite(poly).all():
            raise ValueError("outline has non-finite vertices")
        return poly
    if mesh is None:
        return None
    verts = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, dtype=int)
    if verts.ndim != 2 or verts.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError("mesh must be a triangle mesh with (v, 3) vertices and (f, 3) faces")
    return verts, faces


def _grasp_figure(candidates, panels, *, outline=None, mesh=None, title=None, cone_scale=None,
                 units: Units = Units()) -> Figure:
    """The figure of ``panels``: a list of ``(subtitle, [grasps])`` (:class:`_Grasp`), one panel
    each (2D: side by side; 3D: one row each, a perspective and an orthographic top view), drawn
    over the object (``outline`` in 2D, ``mesh`` in 3D) and the candidates."""
    if cone_scale is not None:
        cone_scale = float(cone_scale)
        if not (math.isfinite(cone_scale) and cone_scale > 0):
            raise ValueError(f"cone_scale must be a positive number, got {cone_scale}")
    geo = _geometry(candidates, outline, mesh)
    extra = None if geo is None else (geo if candidates.dim == 2 else geo[0])
    scale = cone_scale if cone_scale is not None else _default_scale(candidates.points, extra)
    if len(panels) == 1 and panels[0][0]:  # one panel: its subtitle joins the title
        title = "\n".join(t for t in (title, panels[0][0]) if t)
        panels = [(None, panels[0][1])]
    draw = _figure_2d if candidates.dim == 2 else _figure_3d
    return draw(candidates, geo, panels, scale, title, units)


def plot_grasp(path, candidates, contacts, *, outline=None, mesh=None, forces=None, title=None,
               rho=None, cone_scale=None, units: Units = Units()) -> Path:
    """Write a PNG of the candidates, the chosen contacts, their friction cones and (optionally)
    the contact forces. 2D uses ``outline`` ((k, 2) polygon vertices), 3D uses ``mesh`` (a
    ``trimesh.Trimesh``); the other one is ignored. ``forces`` is (m, d), ordered like
    ``contacts``, in the candidates' frame; rho is printed in ``units.force``. Raises IndexError /
    ValueError (and writes nothing) on bad input."""
    return _save_atomic(grasp_figure(candidates, contacts, outline=outline, mesh=mesh, forces=forces, title=title,
                                     rho=rho, cone_scale=cone_scale, units=units), path)


def grasp_figure(candidates, contacts, *, outline=None, mesh=None, forces=None, title=None, rho=None,
                 cone_scale=None, units: Units = Units()) -> Figure:
    """The :class:`~matplotlib.figure.Figure` :func:`plot_grasp` writes (the same arguments, no file)."""
    grasp = _chosen(candidates, contacts, forces)
    sub = None if rho is None else _rho_text(rho, units)
    return _grasp_figure(candidates, [(sub, [grasp])], outline=outline, mesh=mesh, title=title,
                         cone_scale=cone_scale, units=units)


def save_png(fig: Figure, path) -> Path:
    """Write ``fig`` (one of this module's figures) to ``path`` as PNG, atomically; returns ``path``."""
    return _save_atomic(fig, path)


def plot_contacts(path, points, normals, mu, *, forces=None, forces_label="contact forces", mesh=None, outline=None,
                  title=None, units: Units = Units()) -> Path:
    """Write a PNG of contacts that are not drawn from candidates (e.g. a force-closure synthesis,
    :mod:`rexfs.closure`): ``points`` / outward ``normals`` (m, d), ``mu`` (scalar or (m,)),
    ``forces`` (m, d) described by ``forces_label`` in the legend; contacts labelled 0 .. m-1."""
    from ..problem.candidates import Candidates

    cand = Candidates(np.asarray(points, dtype=float), np.asarray(normals, dtype=float), mu, orientation="outward")
    grasp = replace(_chosen(cand, range(cand.n), forces, forces_label), labels=[str(k) for k in range(cand.n)])
    return _save_atomic(_grasp_figure(cand, [(None, [grasp])], outline=outline, mesh=mesh, title=title, units=units),
                        path)


def plot_top_grasps(path, candidates, ranked, *, outline=None, mesh=None, title=None, units: Units = Units()) -> Path:
    """Write a PNG of the K best grasps of a ranked search, one panel per rank: ``ranked`` is a list
    of ``(contacts, forces, rho)`` best first (``forces`` as in :func:`plot_grasp`, or None)."""
    return _save_atomic(top_grasps_figure(candidates, ranked, outline=outline, mesh=mesh, title=title, units=units),
                        path)


def top_grasps_figure(candidates, ranked, *, outline=None, mesh=None, title=None, units: Units = Units()) -> Figure:
    """The :class:`~matplotlib.figure.Figure` :func:`plot_top_grasps` writes: one panel per rank (2D: one
    axes each; 3D: two, a perspective and a top view)."""
    panels = [(f"rank {r}: {_rho_text(rho, units)}", [_chosen(candidates, c, f)])
              for r, (c, f, rho) in enumerate(ranked, start=1)]
    if not panels:
        raise ValueError("ranked must hold at least one grasp")
    return _grasp_figure(candidates, panels, outline=outline, mesh=mesh, title=title, units=units)


def plot_polished(path, candidates, contacts, points, forces, rho, *, rho_discrete=None, outline=None, mesh=None,
                  title=None, units: Units = Units()) -> Path:
    """Write a PNG of a polished grasp (:mod:`rexfs.refine.polish`): the polished contacts
    ``points`` ((m, d), moved on the faces of candidates ``contacts``, whose normals and mu they
    keep; labelled ``p1 .. pm``, they are not candidates) with their cones and ``forces``, beside
    the discrete optimum (candidates ``contacts``, hollow markers labelled by candidate index)."""
    idx = _contact_indices(contacts, candidates.n)
    pts = np.asarray(points, dtype=float)
    if pts.shape != (len(idx), candidates.dim):
        raise ValueError(f"points must have shape ({len(idx)}, {candidates.dim}), got {pts.shape}")
    discrete = _Grasp(candidates.points[idx], candidates.normals[idx], candidates.mu[idx], [f"#{i}" for i in idx],
                      None, f"discrete optimum ({len(idx)} candidates)", color="white", cones=False, side=-1)
    polished = _Grasp(pts, candidates.normals[idx], candidates.mu[idx], [f"p{k + 1}" for k in range(len(idx))],
                      _forces_array(forces, len(idx), candidates.dim), f"polished contacts p1..p{len(idx)}")
    sub = "polished " + _rho_text(rho, units) + ("" if rho_discrete is None else
                                                 f"; discrete optimum {_rho_text(rho_discrete, units)}")
    return _save_atomic(_grasp_figure(candidates, [(sub, [discrete, polished])], outline=outline, mesh=mesh,
                                     title=title, units=units), path)


def _longest_force(panels) -> float | None:
    """The largest finite force magnitude of every grasp of ``panels`` (None: no force to draw), the
    one common arrow scale of a figure, so that arrows compare across panels."""
    norms = [np.linalg.norm(g.forces, axis=1) for _, gs in panels for g in gs if g.forces is not None]
    norms = np.concatenate(norms) if norms else np.zeros(0)
    norms = norms[np.isfinite(norms)]
    return float(norms.max()) if len(norms) and norms.max() > 1e-15 else None


def _legend_handles(cand, grasps, longest, units: Units, *, obj: bool):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=OBJECT_FACE, edgecolor=OBJECT_EDGE, label="object")] if obj else []
    if cand.n > max(len(g.points) for g in grasps):  # else every candidate is a contact
        handles.append(Line2D([], [], marker="o", linestyle="", markersize=3, color=CANDIDATE_COLOR,
                              label=f"candidates ({cand.n})"))
    if any(g.cones for g in grasps):
        handles += [Patch(facecolor=to_rgba(CONE_COLOR, 0.3), edgecolor=CONE_COLOR,
                          label="friction cones (half-angle atan(mu))"),
                    Line2D([], [], color=NORMAL_COLOR, linestyle="--", lw=0.9, label="inward normals")]
    if longest:
        what = next(g.forces_label for g in grasps if g.forces is not None)
        handles.append(Line2D([], [], color=FORCE_COLOR, lw=1.8, label=f"{what} (longest {longest:.3g} {units.force})"))
    handles += [Line2D([], [], marker="o", linestyle="", markersize=8, markerfacecolor=g.color,
                       markeredgecolor="black", label=g.name) for g in grasps]
    return handles


def _limits(extent, pad_frac):
    allp = np.vstack(extent)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = float(max(np.max(hi - lo), 1e-9))
    return lo - pad_frac * span, hi + pad_frac * span, span


def _grid(k: int) -> tuple[int, int]:
    cols = min(k, 3)
    return -(-k // cols), cols


def _wedge(p, a, half, scale):
    base = math.atan2(a[1], a[0])
    ang = np.linspace(base - half, base + half, 33)
    return np.vstack([p, p + scale * np.column_stack([np.cos(ang), np.sin(ang)])])


def _prepare(panels, scale, cone):
    """Per panel, per grasp: ``(grasp, its cones (``cone(point, inward normal, mu, scale)`` polygons
    each) or [], (ok, tails) of its force arrows or None)``; the polygons and points they reach; the
    longest force (one arrow scale for the figure)."""
    longest = _longest_force(panels)
    drawn, extent = [], []
    for _, grasps in panels:
        row = []
        for g in grasps:
            cones = [t for p, n, mu in zip(g.points, g.normals, g.mu) for t in cone(p, -n, math.atan(mu), scale)] \
                if g.cones else []
            forces = None if g.forces is None or not len(g.points) else \
                _force_tails(g.points, g.forces, scale, longest)
            extent += [g.points, *cones] + ([forces[1]] if forces else [])
            row.append((g, cones, forces))
        drawn.append(row)
    return drawn, extent, longest


def _figure_2d(cand, poly, panels, scale, title, units: Units) -> Figure:
    drawn, extent, longest = _prepare(panels, scale, lambda p, a, half, s: [_wedge(p, a, half, s)])
    lo, hi, _ = _limits(extent + [cand.points] + ([] if poly is None else [poly]), 0.08)
    rows, cols = _grid(len(panels))
    fig = _new_figure((6.2 * cols, 5.6 * rows + 1.2), dpi=110, layout="constrained")
    for k, ((sub, _), row) in enumerate(zip(panels, drawn)):
        ax = fig.add_subplot(rows, cols, k + 1)
        _panel_2d(ax, cand, poly, row, scale, lo, hi, units)
        if sub:
            ax.set_title(sub, fontsize=10)
    fig.legend(handles=_legend_handles(cand, panels[0][1], longest, units, obj=poly is not None),
               loc="outside lower center", ncol=2, fontsize=7, framealpha=0.85)
    if title:
        fig.suptitle(title)
    return fig


def _panel_2d(ax, cand, poly, row, scale, lo, hi, units: Units) -> None:
    pts = cand.points
    if poly is not None:
        ax.add_patch(Polygon(poly, closed=True, facecolor=OBJECT_FACE, edgecolor=OBJECT_EDGE,
                             linewidth=1.2, zorder=1))
    ax.scatter(pts[:, 0], pts[:, 1], s=6, c=CANDIDATE_COLOR, linewidths=0, zorder=3)
    for g, wedges, forces in row:
        if wedges:
            ax.add_collection(PolyCollection(wedges, facecolors=CONE_COLOR, edgecolors=CONE_COLOR,
                                             alpha=0.3, linewidths=1.0, zorder=4))
            for p, n in zip(g.points, g.normals):
                tip = p - scale * n
                ax.plot([p[0], tip[0]], [p[1], tip[1]], color=NORMAL_COLOR, linewidth=0.9,
                        linestyle="--", zorder=5)
        if forces is not None:
            ok, tails = forces
            for k in np.flatnonzero(ok):
                ax.annotate("", xy=g.points[k], xytext=tails[k], zorder=7,
                            arrowprops=dict(arrowstyle="-|>", color=FORCE_COLOR, lw=1.8,
                                            shrinkA=0, shrinkB=0, mutation_scale=16))
        c = g.points
        ax.scatter(c[:, 0], c[:, 1], s=70, c=g.color, edgecolors="black", linewidths=0.8, zorder=8)
        for p, n, text in zip(c, g.normals, g.labels):
            # beside the contact (along the surface), away from the force arrow on the normal
            off = scale * (0.3 * g.side * np.array([-n[1], n[0]]) + 0.1 * n)
            ax.annotate(text, xy=p + off, fontsize=8, ha="center", va="center", zorder=9, color="black")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.set_xlabel(_axis("x", units.length))
    ax.set_ylabel(_axis("y", units.length))


def _decimate_mesh(verts: np.ndarray, faces: np.ndarray, max_faces: int):
    """Vertex-clustering decimation (grid cells merged to their mean) down to <= max_faces faces;
    falls back to an evenly spaced subset of faces."""
    if len(faces) <= max_faces:
        return verts, faces
    lo = verts.min(axis=0)
    span = float(np.max(np.ptp(verts, axis=0))) or 1.0
    for res in (96, 72, 56, 44, 34, 26, 20, 15, 11, 8):
        cell = span / res
        g = np.clip(np.floor((verts - lo) / cell).astype(np.int64), 0, res)
        keys = (g[:, 0] * (res + 1) + g[:, 1]) * (res + 1) + g[:, 2]  # 1-D keys: fast unique
        _, inv = np.unique(keys, return_inverse=True)
        inv = inv.reshape(-1)
        nv = int(inv.max()) + 1
        counts = np.bincount(inv, minlength=nv).astype(float)
        newv = np.column_stack([np.bincount(inv, weights=verts[:, j], minlength=nv) for j in range(3)])
        newv /= counts[:, None]
        nf = inv[faces]
        keep = (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])
        nf = nf[keep]
        if len(nf):
            sf = np.sort(nf, axis=1).astype(np.int64)
            _, first = np.unique((sf[:, 0] * nv + sf[:, 1]) * nv + sf[:, 2], return_index=True)
            nf = nf[np.sort(first)]
        if 0 < len(nf) <= max_faces:
            return newv, nf
    sel = np.linspace(0, len(faces) - 1, max_faces).astype(int)
    return verts, faces[sel]


def _cone_triangles(p, a, half, scale) -> list:
    """The friction cone at ``p`` around the inward normal ``a`` as triangles (apex at the contact)."""
    u, v = tangent_frame(a)
    phi = np.linspace(0.0, 2 * math.pi, CONE_SEGMENTS + 1)
    ring = p + scale * (math.cos(half) * a + math.sin(half) * (np.outer(np.cos(phi), u) + np.outer(np.sin(phi), v)))
    return [np.array([p, ring[s], ring[s + 1]]) for s in range(CONE_SEGMENTS)]


def _figure_3d(cand, geo, panels, scale, title, units: Units) -> Figure:
    pts = cand.points
    extent = [pts]
    tris = None
    if geo is not None and len(geo[1]):
        dv, df = _decimate_mesh(*geo, MAX_MESH_FACES)
        tris = dv[df]
        extent.append(geo[0])
    shown = pts
    if cand.n > MAX_DRAWN_CANDIDATES:
        shown = pts[np.linspace(0, cand.n - 1, MAX_DRAWN_CANDIDATES).astype(int)]
    drawn, more, longest = _prepare(panels, scale, _cone_triangles)
    extent += more
    lo, hi, span = _limits(extent, 0.04)
    ranges = np.maximum(hi - lo, 0.05 * span)
    mid = (lo + hi) / 2
    lo, hi = mid - ranges / 2, mid + ranges / 2

    rows = len(panels)
    height = 6.0 * rows + 1.5  # inches: the panels, the legend below and the titles above
    fig = _new_figure((14.0, height), dpi=100)
    cells = fig.add_gridspec(rows, 2, width_ratios=(1.25, 1.0), left=0.02, right=0.98, bottom=1.0 / height,
                             top=1 - (0.8 if title else 0.4) / height, wspace=0.12, hspace=0.2)
    for r, ((sub, _), row) in enumerate(zip(panels, drawn)):
        ax = fig.add_subplot(cells[r, 0], projection="3d", computed_zorder=False)
        _perspective(ax, tris, shown, row, scale, lo, hi, ranges, units)
        ax.set_title("perspective" if not sub else f"{sub}: perspective", fontsize=10)
        top = fig.add_subplot(cells[r, 1])
        _top_view(top, tris, shown, row, lo, hi, units)
        top.set_title("top view (x-y, looking down -z)" if not sub else f"{sub}: top view (looking down -z)",
                      fontsize=10)
    fig.legend(handles=_legend_handles(cand, panels[0][1], longest, units, obj=tris is not None), loc="lower center",
               ncol=3, fontsize=8, framealpha=0.9)
    if title:
        fig.suptitle(title, y=1 - 0.15 / height, va="top")
    return fig


def _perspective(ax, tris, shown, row, scale, lo, hi, ranges, units: Units) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    # Fixed layering (object, candidates, cones, normals, forces, contacts) reads better than
    # matplotlib's per-artist depth sorting, which hides contacts behind translucent faces.
    many = tris is not None and len(tris) > 1500
    if tris is not None:
        ax.add_collection3d(Poly3DCollection(tris, facecolors=to_rgba(OBJECT_FACE, 0.12 if many else 0.2),
                                             edgecolors=to_rgba(OBJECT_EDGE, 0.07 if many else 0.35),
                                             linewidths=0.3, zorder=1))
    ax.scatter(shown[:, 0], shown[:, 1], shown[:, 2], s=2, c=CANDIDATE_COLOR, alpha=0.5,
               depthshade=False, linewidths=0, zorder=2)
    for g, cones, forces in row:
        if cones:
            ax.add_collection3d(Poly3DCollection(cones, facecolors=to_rgba(CONE_COLOR, 0.28),
                                                 edgecolors=to_rgba(CONE_COLOR, 0.6), linewidths=0.3, zorder=3))
            for p, n in zip(g.points, g.normals):
                tip = p - scale * n
                ax.plot([p[0], tip[0]], [p[1], tip[1]], [p[2], tip[2]], color=NORMAL_COLOR,
                        linewidth=0.9, linestyle="--", zorder=4)
        if forces is not None and forces[0].any():
            ok, tails = forces
            t, dvec = tails[ok], g.points[ok] - tails[ok]
            ax.quiver(t[:, 0], t[:, 1], t[:, 2], dvec[:, 0], dvec[:, 1], dvec[:, 2], color=FORCE_COLOR,
                      linewidths=1.8, arrow_length_ratio=0.25, normalize=False, zorder=5)
        c = g.points
        ax.scatter(c[:, 0], c[:, 1], c[:, 2], s=60, c=g.color, edgecolors="black", linewidths=0.6,
                   depthshade=False, alpha=1.0, zorder=6)
        for p, n, text in zip(c, g.normals, g.labels):
            q = p + scale * (0.3 * n + 0.25 * g.side * tangent_frame(n)[0])
            ax.text(q[0], q[1], q[2], text, fontsize=7, color="black", zorder=7)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(ranges), zoom=0.85)  # room for the axis labels of a tall or flat object
    ax.view_init(elev=25, azim=-60)
    for axis, name, r in zip((ax.xaxis, ax.yaxis, ax.zaxis), "xyz", ranges):
        axis.set_major_locator(MaxNLocator(2 + int(3 * r / ranges.max())))  # a short side gets fewer ticks
        axis.set_label_text(_axis(name, units.length), fontsize=9)
    ax.tick_params(labelsize=7)


def _top_view(ax, tris, shown, row, lo, hi, units: Units) -> None:
    """The orthographic projection on x-y: the object's silhouette, the candidates, the cones'
    shadows, the forces' projections and the contacts."""
    if tris is not None:
        ax.add_collection(PolyCollection(tris[:, :, :2], facecolors=OBJECT_FACE, edgecolors="none", zorder=1))
    ax.scatter(shown[:, 0], shown[:, 1], s=2, c=CANDIDATE_COLOR, alpha=0.5, linewidths=0, zorder=2)
    reach = 1e-3 * float(np.max(hi - lo))
    for g, cones, forces in row:
        if cones:
            ax.add_collection(PolyCollection([t[:, :2] for t in cones], facecolors=to_rgba(CONE_COLOR, 0.15),
                                             edgecolors="none", zorder=3))
        if forces is not None:
            ok, tails = forces
            for k in np.flatnonzero(ok):
                if np.linalg.norm(g.points[k, :2] - tails[k, :2]) > reach:  # a vertical force has no shadow
                    ax.annotate("", xy=g.points[k, :2], xytext=tails[k, :2], zorder=5,
                                arrowprops=dict(arrowstyle="-|>", color=FORCE_COLOR, lw=1.5,
                                                shrinkA=0, shrinkB=0, mutation_scale=12))
        c = g.points
        ax.scatter(c[:, 0], c[:, 1], s=60, c=g.color, edgecolors="black", linewidths=0.6, zorder=6)
        for p, text in zip(c, g.labels):
            ax.annotate(text, xy=p[:2], xytext=(5 * g.side, 5 * g.side), textcoords="offset points", fontsize=7,
                        ha="left" if g.side > 0 else "right", va="bottom" if g.side > 0 else "top", zorder=7)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.set_xlabel(_axis("x", units.length), fontsize=9)
    ax.set_ylabel(_axis("y", units.length), fontsize=9)
    ax.tick_params(labelsize=7)


# --------------------------------------------------------------------------------------------- #
# table pictures
# --------------------------------------------------------------------------------------------- #

def _num(v):
    """float(v) or None for missing / non-numeric / non-finite values."""
    if v is None or isinstance(v, bool):
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _check_keys(rows: Sequence[Mapping], keys) -> None:
    if not rows:
        return
    for key in keys:
        if not any(key in r for r in rows):
            raise ValueError(f"no row has the column {key!r}")


def _xy(rows, x, y, logy, logx=False):
    pairs = []
    for r in rows:
        xv, yv = _num(r.get(x)), _num(r.get(y))
        if xv is None or yv is None or (logy and yv <= 0) or (logx and xv <= 0):
            continue
        pairs.append((xv, yv))
    pairs.sort()
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def _plain_log_formatter(**kw):
    """matplotlib's log-axis tick labels (which ticks get one), written as plain numbers (0.3, 2,
    500) rather than 3e-01 or 2 x 10^0."""
    from matplotlib.ticker import LogFormatter

    class Plain(LogFormatter):
        def _num_to_string(self, x, vmin, vmax):
            return f"{x:g}"

    return Plain(**kw)


def _line_plot(lines, *, title, xlabel, ylabel, logy, logx=False, legend_title=None) -> Figure:
    fig = _new_figure((7.0, 4.8), dpi=110, layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    markers = "osD^vP*Xhp<>"
    drawn = 0
    for k, (label, xs, ys) in enumerate(lines):
        if len(xs) == 0:
            continue
        ax.plot(xs, ys, marker=markers[k % len(markers)], markersize=5, linewidth=1.5, label=label)
        drawn += 1
    if drawn:
        for on, axis, scale, k in ((logy, ax.yaxis, ax.set_yscale, 2), (logx, ax.xaxis, ax.set_xscale, 1)):
            if on:
                scale("log")
                axis.set_major_formatter(_plain_log_formatter(labelOnlyBase=False))
                axis.set_minor_formatter(_plain_log_formatter(labelOnlyBase=False, minor_thresholds=(1, 0.4)))
            elif all(float(v).is_integer() for line in lines for v in line[k]):  # counts: no 3.5 contacts
                axis.set_major_locator(MaxNLocator(integer=True))
        if drawn > 4:  # many lines: the legend beside the axes, never over the data
            fig.set_figwidth(fig.get_figwidth() + 2.5)
            fig.legend(loc="outside right upper", fontsize=8, title=legend_title, title_fontsize=8)
        else:
            ax.legend(fontsize=8, title=legend_title, title_fontsize=8)
    else:
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center",
                fontsize=14, color="gray")
    ax.grid(True, which="both", linewidth=0.4, alpha=0.5)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    return fig


def series_rows(rows: Sequence[Mapping], label, x: str) -> list[dict]:
    """``rows`` with a ``series`` column: ``label(row)`` followed by every grid field (a
    ``field:<name>`` column of :func:`rexfs.experiments.report.collect`) that varies among the rows
    of one series and does not alone determine ``x`` (a field that does, e.g. the sampling count
    against the candidates, is what the line runs along). One line therefore never joins points
    of different configurations (two objects at the same ``x``)."""
    rows = [dict(r) for r in rows]
    groups = [label(r) for r in rows]
    kept = []
    for f in sorted({k for r in rows for k in r if k.startswith("field:")}):
        vals = [str(r.get(f)) for r in rows]
        varies = len(set(zip(groups, vals))) > len(set(groups))
        along_x = all(len({r.get(x) for r, v in zip(rows, vals) if v == val}) == 1 for val in set(vals))
        if varies and not along_x:
            kept.append(f)
            groups = [f"{g}, {f[len('field:'):]} = {_fmt(r.get(f))}" for g, r in zip(groups, rows)]
    return [r | {"series": g} for r, g in zip(rows, groups)]


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def plot_table_trend(path, table, *, x, y, series, title=None, xlabel=None, ylabel=None,
                     logy=False, legend_title=None) -> Path:
    """Write a PNG line plot of ``y`` against ``x`` from a list of dict rows, one line (with
    markers) per distinct value of the ``series`` column (legend titled ``legend_title``, default
    the column's name). Rows with a missing / non-numeric x or y (or y <= 0 on a log axis) are
    skipped; a column name that no row has raises ValueError."""
    rows = list(table)
    _check_keys(rows, (x, y, series))
    groups: dict = {}
    for r in rows:
        groups.setdefault(r.get(series), []).append(r)
    keys = list(groups)
    try:
        keys.sort()
    except TypeError:
        pass  # mixed types: keep first-appearance order
    lines = [(str(key), *_xy(groups[key], x, y, logy)) for key in keys]
    return _save_atomic(_line_plot(lines, title=title, xlabel=xlabel or x, ylabel=ylabel or y, logy=logy,
                                   legend_title=series if legend_title is None else legend_title), path)


def plot_scaling(path, rows, *, x, ys: dict[str, str], ylabel=None, xlabel=None, title=None, logy=True,
                 logx=False) -> Path:
    """Write a PNG with several y columns (``ys``: legend label -> column) against one x column,
    log-y by default (``logx=True`` also makes x logarithmic), with markers. ``ylabel`` says what
    the columns measure, with its unit (default: the legend labels); ``xlabel`` defaults to the
    x column's name."""
    rows = list(rows)
    if not ys:
        raise ValueError("ys must name at least one column")
    _check_keys(rows, (x, *ys.values()))
    lines = [(str(label), *_xy(rows, x, key, logy, logx)) for label, key in ys.items()]
    return _save_atomic(_line_plot(lines, title=title, xlabel=xlabel or x, ylabel=ylabel or ", ".join(map(str, ys)),
                                   logy=logy, logx=logx), path)


def plot_gap(path, trace: Mapping, *, title=None, unit: str = "force unit") -> Path:
    """Write the anytime trace of a search (``result.json``'s ``trace``: ``time_s``, ``incumbent``
    (None: no grasp yet), ``lower_bound``) as a PNG: above, the incumbent's rho and the proved lower
    bound (``unit``) against time; below, the relative gap (incumbent - bound) / incumbent on a log
    axis. A gap of 0 (the optimum proved) cannot sit on a log axis: it is marked by a vertical line."""
    t = np.asarray(trace["time_s"], float)
    inc = np.array([np.nan if v is None else float(v) for v in trace["incumbent"]])
    low = np.array([np.nan if v is None or isinstance(v, str) else float(v) for v in trace["lower_bound"]])
    if not (len(t) == len(inc) == len(low)) or len(t) == 0:
        raise ValueError("trace: time_s, incumbent and lower_bound must be equally long and not empty")
    fig = _new_figure((7.0, 5.6), dpi=110, layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    top.step(t, inc, where="post", marker="o", markersize=3, linewidth=1.5, label="incumbent rho (best found)")
    top.step(t, low, where="post", marker="s", markersize=3, linewidth=1.5, label="proved lower bound")
    top.set_ylabel(_axis("rho", unit))
    top.legend(fontsize=8)
    with np.errstate(divide="ignore", invalid="ignore"):
        gap = (inc - low) / inc
    shown = np.isfinite(gap) & (gap > 0)
    closed = np.flatnonzero(np.isfinite(gap) & (gap <= 0))
    tg, gg = t[shown], gap[shown]
    if len(closed) and len(tg):  # the last gap holds until the proof
        tg, gg = np.append(tg, t[closed[0]]), np.append(gg, gg[-1])
    bottom.step(tg, gg, where="post", marker="o", markersize=3, linewidth=1.5, color="C2",
                label="relative gap (incumbent - bound) / incumbent")
    if len(closed):
        for ax in (top, bottom):
            ax.axvline(t[closed[0]], color="k", linestyle="--", linewidth=1.0,
                       label=f"gap 0: optimum proved at {t[closed[0]]:.3g} s" if ax is bottom else None)
    if shown.any():
        bottom.set_yscale("log")
    bottom.set_ylabel("relative gap (1)")
    bottom.set_xlabel("time since the search started (s)")
    bottom.legend(fontsize=8)
    for ax in (top, bottom):
        ax.grid(True, which="both", linewidth=0.4, alpha=0.5)
    if title:
        top.set_title(title, fontsize=10)
    return _save_atomic(fig, path)
