"""PNG pictures of grasps and of result tables.

Everything renders through :class:`matplotlib.figure.Figure` with an Agg canvas: no pyplot, no
global state, no display needed. Every function writes its PNG atomically (a temporary file in the
target folder, then :func:`os.replace`), so a failing call never leaves a half-written picture, and
input is checked before anything is written.

Conventions follow :mod:`rexfs.problem.candidates`: normals are *outward*; contact forces push *into* the
object, so friction cones open around the inward normal ``-n`` with half-angle ``atan(mu)`` and a
force arrow ends (head) at its contact point with its tail outside the object.
"""

from __future__ import annotations

import math
import os
import secrets
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from ..spatial import tangent_frame

__all__ = ["plot_grasp", "plot_table_trend", "plot_scaling"]

CONTACT_COLOR = "#ff0000"
CONE_COLOR = "#2ca02c"
FORCE_COLOR = "#1f3fff"
CANDIDATE_COLOR = "#555555"
NORMAL_COLOR = "#1a5e1a"
OBJECT_FACE = "#d3d3d3"
OBJECT_EDGE = "#707070"

MAX_MESH_FACES = 4000
MAX_DRAWN_CANDIDATES = 3000
CONE_SEGMENTS = 16


# --------------------------------------------------------------------------------------------- #
# helpers
# --------------------------------------------------------------------------------------------- #

def _new_figure(figsize, dpi=100) -> Figure:
    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _save_atomic(fig: Figure, path) -> Path:
    """Render ``fig`` to ``path`` as PNG via a temporary file in the same folder + os.replace."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # mode honours the umask
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format="png")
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


def _title_text(title, rho) -> str | None:
    parts = []
    if title:
        parts.append(str(title))
    if rho is not None:
        try:
            parts.append(f"rho = {float(rho):.3g}")
        except (TypeError, ValueError):
            parts.append(f"rho = {rho}")
    return "\n".join(parts) if parts else None


def _default_scale(points: np.ndarray, extra=None) -> float:
    diam = float(np.linalg.norm(np.ptp(points, axis=0))) if len(points) > 1 else 0.0
    if diam <= 1e-12 and extra is not None and len(extra) > 1:
        diam = float(np.linalg.norm(np.ptp(extra, axis=0)))
    return 0.15 * diam if diam > 1e-12 else 1.0


def _force_tails(p: np.ndarray, f: np.ndarray, scale: float):
    """Arrow tails so that each arrow ends at its contact; the longest arrow has length ``scale``."""
    norms = np.linalg.norm(f, axis=1)
    ok = np.isfinite(norms) & (norms > 1e-15)
    if not ok.any():
        return ok, p.copy()
    s = scale / norms[ok].max()
    tails = p.copy()
    tails[ok] = p[ok] - f[ok] * s
    return ok, tails


# --------------------------------------------------------------------------------------------- #
# grasp pictures
# --------------------------------------------------------------------------------------------- #

def plot_grasp(path, candidates, contacts, *, outline=None, mesh=None, forces=None, title=None,
               rho=None, cone_scale=None) -> Path:
    """Write a PNG of the candidates, the chosen contacts, their friction cones and (optionally)
    the contact forces. 2D uses ``outline`` ((k, 2) polygon vertices), 3D uses ``mesh`` (a
    ``trimesh.Trimesh``); the other one is ignored. ``forces`` is (m, d), ordered like
    ``contacts``, in the candidates' frame. Raises IndexError / ValueError (and writes nothing)
    on bad input."""
    d = candidates.dim
    idx = _contact_indices(contacts, candidates.n)
    f = _forces_array(forces, len(idx), d)
    if cone_scale is not None:
        cone_scale = float(cone_scale)
        if not (math.isfinite(cone_scale) and cone_scale > 0):
            raise ValueError(f"cone_scale must be a positive number, got {cone_scale}")
    if d == 2:
        poly = None
        if outline is not None:
            poly = np.asarray(outline, dtype=float)
            if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
                raise ValueError(f"outline must be a (k >= 3, 2) array of vertices, got shape {poly.shape}")
            if not np.isfinite(poly).all():
                raise ValueError("outline has non-finite vertices")
        scale = cone_scale if cone_scale is not None else _default_scale(candidates.points, poly)
        fig = _grasp_2d(candidates, idx, poly, f, scale, _title_text(title, rho))
    else:
        verts = faces = None
        if mesh is not None:
            verts = np.asarray(mesh.vertices, dtype=float)
            faces = np.asarray(mesh.faces, dtype=int)
            if verts.ndim != 2 or verts.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
                raise ValueError("mesh must be a triangle mesh with (v, 3) vertices and (f, 3) faces")
        scale = cone_scale if cone_scale is not None else _default_scale(candidates.points, verts)
        fig = _grasp_3d(candidates, idx, verts, faces, f, scale, _title_text(title, rho))
    return _save_atomic(fig, path)


def _grasp_2d(cand, idx, poly, forces, scale, title) -> Figure:
    fig = _new_figure((7.0, 7.0), dpi=110)
    ax = fig.add_subplot(1, 1, 1)
    pts, nrm, mu = cand.points, cand.normals, cand.mu
    extent = [pts]

    if poly is not None:
        ax.add_patch(Polygon(poly, closed=True, facecolor=OBJECT_FACE, edgecolor=OBJECT_EDGE,
                             linewidth=1.2, zorder=1))
        extent.append(poly)

    ax.scatter(pts[:, 0], pts[:, 1], s=6, c=CANDIDATE_COLOR, linewidths=0, zorder=3,
               label=f"candidates ({cand.n})")

    wedges = []
    for i in idx:
        p, a = pts[i], -nrm[i]
        half = math.atan(mu[i])
        base = math.atan2(a[1], a[0])
        ang = np.linspace(base - half, base + half, 33)
        arc = p + scale * np.column_stack([np.cos(ang), np.sin(ang)])
        wedges.append(np.vstack([p, arc]))
        extent.append(arc)
        tip = p + scale * a
        ax.plot([p[0], tip[0]], [p[1], tip[1]], color=NORMAL_COLOR, linewidth=0.9,
                linestyle="--", zorder=5)
    if wedges:
        ax.add_collection(PolyCollection(wedges, facecolors=CONE_COLOR, edgecolors=CONE_COLOR,
                                         alpha=0.3, linewidths=1.0, zorder=4,
                                         label="friction cones"))

    if forces is not None and len(idx):
        p = pts[idx]
        ok, tails = _force_tails(p, forces, scale)
        for k in np.flatnonzero(ok):
            ax.annotate("", xy=p[k], xytext=tails[k], zorder=7,
                        arrowprops=dict(arrowstyle="-|>", color=FORCE_COLOR, lw=1.8,
                                        shrinkA=0, shrinkB=0, mutation_scale=16))
        ax.plot([], [], color=FORCE_COLOR, lw=1.8, label="contact forces")  # legend entry
        extent.append(tails)

    if len(idx):
        c = pts[idx]
        ax.scatter(c[:, 0], c[:, 1], s=70, c=CONTACT_COLOR, edgecolors="black", linewidths=0.8,
                   zorder=8, label=f"contacts ({len(idx)})")
        for k, i in enumerate(idx):
            # beside the contact (along the surface), away from the force arrow on the normal
            off = scale * (0.3 * np.array([-nrm[i][1], nrm[i][0]]) + 0.1 * nrm[i])
            ax.annotate(f"{k}:#{i}", xy=c[k] + off, fontsize=8, ha="center", va="center",
                        zorder=9, color="black")

    allp = np.vstack(extent)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = float(max(np.max(hi - lo), 1e-9))
    pad = 0.08 * span
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.85)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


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


def _grasp_3d(cand, idx, verts, faces, forces, scale, title) -> Figure:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: F401  (registers "3d")

    pts, nrm, mu = cand.points, cand.normals, cand.mu
    extent = [pts]

    tris = None
    if verts is not None and len(faces):
        dv, df = _decimate_mesh(verts, faces, MAX_MESH_FACES)
        tris = dv[df]
        extent.append(verts)

    if cand.n > MAX_DRAWN_CANDIDATES:
        shown = pts[np.linspace(0, cand.n - 1, MAX_DRAWN_CANDIDATES).astype(int)]
    else:
        shown = pts

    cones = []
    for i in idx:
        p, a = pts[i], -nrm[i]
        half = math.atan(mu[i])
        u, v = tangent_frame(a)
        phi = np.linspace(0.0, 2 * math.pi, CONE_SEGMENTS + 1)
        ring = p + scale * (math.cos(half) * a
                            + math.sin(half) * (np.outer(np.cos(phi), u) + np.outer(np.sin(phi), v)))
        cones.extend(np.array([p, ring[s], ring[s + 1]]) for s in range(CONE_SEGMENTS))
        extent.append(ring)

    fp = tails = ok = None
    if forces is not None and len(idx):
        fp = pts[idx]
        ok, tails = _force_tails(fp, forces, scale)
        extent.append(tails)

    allp = np.vstack(extent)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = float(max(np.max(hi - lo), 1e-9))
    pad = 0.04 * span
    lo, hi = lo - pad, hi + pad
    ranges = np.maximum(hi - lo, 0.05 * span)
    mid = (lo + hi) / 2
    lo, hi = mid - ranges / 2, mid + ranges / 2

    many = tris is not None and len(tris) > 1500
    mesh_face = to_rgba(OBJECT_FACE, 0.12 if many else 0.2)
    mesh_edge = to_rgba(OBJECT_EDGE, 0.07 if many else 0.35)

    fig = _new_figure((13.0, 6.5), dpi=100)
    views = [(25, -60, "perspective"), (90, -90, "top view (looking down -z)")]
    for k, (elev, azim, name) in enumerate(views):
        # Fixed layering (object, candidates, cones, normals, forces, contacts) reads better than
        # matplotlib's per-artist depth sorting, which hides contacts behind translucent faces.
        ax = fig.add_subplot(1, 2, k + 1, projection="3d", computed_zorder=False)
        if tris is not None:
            ax.add_collection3d(Poly3DCollection(tris, facecolors=mesh_face, edgecolors=mesh_edge,
                                                 linewidths=0.3, zorder=1))
        ax.scatter(shown[:, 0], shown[:, 1], shown[:, 2], s=2, c=CANDIDATE_COLOR, alpha=0.5,
                   depthshade=False, linewidths=0, zorder=2)
        if cones:
            ax.add_collection3d(Poly3DCollection(cones, facecolors=to_rgba(CONE_COLOR, 0.28),
                                                 edgecolors=to_rgba(CONE_COLOR, 0.6),
                                                 linewidths=0.3, zorder=3))
        for i in idx:
            p, tip = pts[i], pts[i] - scale * nrm[i]
            ax.plot([p[0], tip[0]], [p[1], tip[1]], [p[2], tip[2]], color=NORMAL_COLOR,
                    linewidth=0.9, linestyle="--", zorder=4)
        if fp is not None and ok.any():
            t, dvec = tails[ok], fp[ok] - tails[ok]
            ax.quiver(t[:, 0], t[:, 1], t[:, 2], dvec[:, 0], dvec[:, 1], dvec[:, 2],
                      color=FORCE_COLOR, linewidths=1.8, arrow_length_ratio=0.25, normalize=False,
                      zorder=5)
        if len(idx):
            c = pts[idx]
            ax.scatter(c[:, 0], c[:, 1], c[:, 2], s=60, c=CONTACT_COLOR, edgecolors="black",
                       linewidths=0.6, depthshade=False, alpha=1.0, zorder=6)
            for j, i in enumerate(idx):
                q = c[j] + nrm[i] * scale * 0.3
                ax.text(q[0], q[1], q[2], f"{j}:#{i}", fontsize=7, color="black", zorder=7)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(ranges))
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        if elev == 90:  # z ticks collapse onto one edge when looking straight down
            ax.set_zticks([])
        else:
            ax.set_zlabel("z")
        ax.tick_params(labelsize=7)
        ax.set_title(name, fontsize=9)
    if title:
        fig.suptitle(title)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.04, top=0.88 if title else 0.94, wspace=0.05)
    return fig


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


def _line_plot(lines, *, title, xlabel, ylabel, logy, logx=False) -> Figure:
    fig = _new_figure((7.0, 4.8), dpi=110)
    ax = fig.add_subplot(1, 1, 1)
    markers = "osD^vP*Xhp<>"
    drawn = 0
    for k, (label, xs, ys) in enumerate(lines):
        if len(xs) == 0:
            continue
        ax.plot(xs, ys, marker=markers[k % len(markers)], markersize=5, linewidth=1.5, label=label)
        drawn += 1
    if drawn:
        if logy:
            ax.set_yscale("log")
        if logx:
            ax.set_xscale("log")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center",
                fontsize=14, color="gray")
    ax.grid(True, which="both", linewidth=0.4, alpha=0.5)
    if xlabel:
        ax.set_xlabel(xlabel)
    if ylabel:
        ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


def plot_table_trend(path, table, *, x, y, series, title=None, xlabel=None, ylabel=None,
                     logy=False) -> Path:
    """Write a PNG line plot of ``y`` against ``x`` from a list of dict rows, one line (with
    markers) per distinct value of the ``series`` column. Rows with a missing / non-numeric x or y
    (or y <= 0 on a log axis) are skipped; a column name that no row has raises ValueError."""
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
    lines = []
    for key in keys:
        xs, ys = _xy(groups[key], x, y, logy)
        lines.append((f"{series} = {key}", xs, ys))
    fig = _line_plot(lines, title=title, xlabel=xlabel or x, ylabel=ylabel or y, logy=logy)
    return _save_atomic(fig, path)


def plot_scaling(path, rows, *, x, ys: dict[str, str], title=None, logy=True, logx=False) -> Path:
    """Write a PNG with several y columns (``ys``: legend label -> column) against one x column,
    log-y by default (``logx=True`` also makes x logarithmic), with markers."""
    rows = list(rows)
    if not ys:
        raise ValueError("ys must name at least one column")
    _check_keys(rows, (x, *ys.values()))
    lines = []
    for label, key in ys.items():
        xs, yv = _xy(rows, x, key, logy, logx)
        lines.append((str(label), xs, yv))
    ylabel = next(iter(ys.values())) if len(ys) == 1 else None
    fig = _line_plot(lines, title=title, xlabel=x, ylabel=ylabel, logy=logy, logx=logx)
    return _save_atomic(fig, path)
