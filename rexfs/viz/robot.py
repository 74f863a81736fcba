"""Pictures for robot jobs: a posture (links as segments between joint frames, finger faces, object
mesh, contacts) and a reachability map (3D scatter by outcome, SDP-call histogram)."""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import MaxNLocator

from .plots import _new_figure, _save_atomic

__all__ = ["plot_posture", "plot_reach_map", "OUTCOME_COLORS"]

OUTCOME_COLORS = {"reachable": "tab:green", "unreachable": "tab:red", "unknown": "tab:blue",
                  "numerical_failure": "black"}


def _draw_robot(ax, chain, angles, faces=(), color="0.25", alpha=1.0):
    poses = chain.fk(angles)
    for j in chain.joints:
        a, b = poses[j.parent][1], poses[j.child][1]
        ax.plot(*np.column_stack([a, b]), color=color, lw=2.0, alpha=alpha, axlim_clip=True)  # a close-up clips
    for name in chain.links:
        ax.scatter(*poses[name][1], s=6, color=color, alpha=alpha, axlim_clip=True)
    for f in faces:
        R, p = poses[f.link]
        V = (R @ f.vertices.T).T + p
        V = np.vstack([V, V[:1]])
        ax.plot(V[:, 0], V[:, 1], V[:, 2], color="tab:orange", lw=1.5, alpha=alpha, axlim_clip=True)
    return poses


def _label_axes(ax):
    """Axis labels in metres (the URDF's unit) with few enough ticks that labels and ticks do not collide."""
    for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y"), (ax.zaxis, "z")):
        axis.set_major_locator(MaxNLocator(5))
        axis.set_label_text(f"{name} (m)")
        axis.labelpad = 10
    ax.tick_params(labelsize=8, pad=2)
    ax.set_box_aspect(None, zoom=0.88)  # room for the labels inside the panel


def _equal_axes(ax, pts):
    pts = np.asarray(pts, float)
    lo, hi = pts.min(0), pts.max(0)
    c, r = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-3) * 1.05
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    _label_axes(ax)


def plot_posture(path, chain, postures, *, faces=(), mesh=None, contacts=None, targets=None, title=None,
                 views=((25, -60), (10, 30)), zoom=None):
    """``postures``: list of ``(angles, label, color)``; ``mesh`` a trimesh in world coordinates;
    ``contacts`` ``(k, 3)`` object points; ``targets`` ``(k, 3)`` palm targets; all in metres in the
    robot's base frame. Two views side by side; ``zoom = (centre, half_size)`` makes the second a
    close-up of that cube."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig = _new_figure((11, 5.2), dpi=100)
    for v, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), v + 1, projection="3d")
        pts = [np.zeros((1, 3))]
        for angles, label, color in postures:
            poses = _draw_robot(ax, chain, angles, faces, color=color)
            pts.append(np.array([p for _, p in poses.values()]))
            ax.plot([], [], color=color, label=label)
        if mesh is not None:
            ax.plot_trisurf(mesh.vertices[:, 0], mesh.vertices[:, 1], mesh.vertices[:, 2], triangles=mesh.faces,
                            color="tab:cyan", alpha=0.35, linewidth=0)
            pts.append(mesh.vertices)
        if contacts is not None and len(contacts):
            c = np.asarray(contacts, float)
            ax.scatter(c[:, 0], c[:, 1], c[:, 2], s=25, color="tab:red", depthshade=False, label="contacts")
        if targets is not None and len(targets):
            t = np.asarray(targets, float)
            ax.scatter(t[:, 0], t[:, 1], t[:, 2], s=30, marker="x", color="k", label="palm target")
            pts.append(t)
        if zoom is not None and v == len(views) - 1:
            c, r = np.asarray(zoom[0], float), float(zoom[1])
            _equal_axes(ax, np.vstack([c - r, c + r]))
            ax.set_title(f"close-up ({2 * r:.2g} m cube around the contacts)", fontsize=9)
        else:
            _equal_axes(ax, np.vstack(pts))
            ax.set_title(f"view from elevation {elev}°, azimuth {azim}°", fontsize=9)
        ax.view_init(elev=elev, azim=azim)
        if v == 0:
            extra = ([Line2D([], [], color="tab:orange", lw=1.5, label="finger faces")] if len(faces) else []) \
                + ([Patch(color="tab:cyan", alpha=0.35, label="object")] if mesh is not None else [])
            handles, _ = ax.get_legend_handles_labels()
            ax.legend(handles=handles + extra, loc="upper left", fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save_atomic(fig, path)


def plot_reach_map(path, targets, outcomes, sdp_calls, *, title=None):
    """3D scatter of the targets coloured by outcome, and the histogram of SDP calls of the
    reachable ones (Fig. 13-14 of Dai-Majumdar-Tedrake)."""
    T = np.asarray(targets, float)
    out = np.asarray(outcomes)
    calls = np.asarray(sdp_calls)
    fig = _new_figure((11, 4.8), dpi=100)
    fig.subplots_adjust(left=0.02, right=0.97, wspace=0.35)  # the 3D z label clear of the histogram
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    for name, color in OUTCOME_COLORS.items():
        sel = out == name
        if sel.any():
            ax.scatter(T[sel, 0], T[sel, 1], T[sel, 2], s=3 if len(T) > 2000 else 8, color=color,
                       alpha=0.6, label=f"{name} ({int(sel.sum())})", depthshade=False)
    _label_axes(ax)
    ax.set_title("palm targets by outcome (robot base frame)", fontsize=9)
    ax.legend(loc="upper left", fontsize=7, markerscale=3)
    ax2 = fig.add_subplot(1, 2, 2)
    ok = calls[out == "reachable"]
    if len(ok):
        bins = np.arange(0.5, max(int(ok.max()), 5) + 1.5)
        ax2.hist(ok, bins=bins, color="tab:green")
        within = float(np.mean(ok <= 5)) * 100
        ax2.set_title(f"SDP calls of reachable answers ({within:.1f} % within 5)", fontsize=9)
    ax2.set_xlabel("SDP calls per target")
    ax2.set_ylabel("reachable targets")
    if title:
        fig.suptitle(title, fontsize=10)
    return _save_atomic(fig, path)
