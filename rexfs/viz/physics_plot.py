"""``physics.png``: the slip of a grasp's contacts against time in the physics check
(:mod:`rexfs.physics.check`), drawn on a :class:`matplotlib.figure.Figure` with an Agg canvas (no
pyplot, no global matplotlib state), written atomically as :mod:`.plots` writes every PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .plots import _new_figure, _save_atomic

__all__ = ["physics_figure", "plot_physics"]

SLIP_FLOOR = 1e-9  # slips below it drawn at it (a log axis has no zero)
DPI = 110


def physics_figure(result, title: str, hold_slip: float) -> Figure:
    """The largest tangential slip at a contact (fraction of the object's size, log scale) against
    time (s, simulated) of every vertex's nominal run and of the controls at vertex 0 of ``result``
    (a :class:`rexfs.physics.check.Check`); ``hold_slip``, the hold threshold, dashed."""
    fig = _new_figure((8, 5))
    ax = fig.add_subplot()
    labelled = set()
    for j, v in enumerate(result.vertices):
        t, d = result.trajectories[j]
        label = f"W_R vertices, nominal run: {'held' if v['held'] else 'slipped'}"
        ax.plot(t, np.maximum(d, SLIP_FLOOR), color="tab:green" if v["held"] else "tab:red", lw=0.8, alpha=0.6,
                label=None if label in labelled else label)
        labelled.add(label)
    for name, color, ls in zip(result.controls, ("tab:orange", "tab:purple", "tab:brown"), ("-", "--", "-.")):
        t, d = result.trajectories[name]
        ax.plot(t, np.maximum(d, SLIP_FLOOR), color=color, ls=ls, lw=1.5, label=f"control at vertex 0: {name}")
    ax.axhline(hold_slip, color="k", ls="--", lw=1, label=f"hold threshold {hold_slip:g}")
    ax.axvline(result.settings.ramp, color="grey", ls=":", lw=1, label="end of the ramp")
    ax.set_yscale("log")
    ax.set_xlabel("time (s, simulated)")
    ax.set_ylabel("largest tangential slip at a contact (fraction of the object's size)")
    s = result.summary()
    ax.set_title(f"{title}\n{s['held']}/{s['vertices']} vertices held; controls slipped: "
                 + ", ".join(f"{k} {v}/{s['vertices']}" for k, v in s["controls_slipped"].items()), fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig


def plot_physics(path, result, title: str, hold_slip: float) -> Path:
    """Write :func:`physics_figure` to ``path`` as PNG (at :data:`DPI`), atomically; returns ``path``."""
    return _save_atomic(physics_figure(result, title, hold_slip), path, dpi=DPI)
