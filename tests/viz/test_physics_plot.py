"""``physics.png`` (:mod:`rexfs.viz.physics_plot`) is drawn on a Figure of its own: no pyplot and no
``matplotlib.use`` anywhere in the package, so a plot never changes a caller's matplotlib state."""

from __future__ import annotations

import ast
from pathlib import Path
from types import SimpleNamespace

import matplotlib
import numpy as np

from rexfs.viz.physics_plot import physics_figure, plot_physics

PKG = Path(__file__).resolve().parents[2] / "rexfs"


def _global_matplotlib_uses(path: Path) -> list[str]:
    """``matplotlib.pyplot`` imported or ``matplotlib.use`` called in ``path``'s source."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Attribute) and node.attr == "use" and getattr(node.value, "id", "") == "matplotlib":
            found.append("matplotlib.use")
        found += [n for n in names if n.startswith("matplotlib.pyplot")]
    return found


def test_no_pyplot_and_no_matplotlib_use_in_the_package(tmp_path):
    users = {str(p.relative_to(PKG)): u for p in sorted(PKG.rglob("*.py")) if (u := _global_matplotlib_uses(p))}
    assert not users, f"global matplotlib state in rexfs/: {users}"
    probe = tmp_path / "probe.py"  # the check sees every form
    probe.write_text("import matplotlib\nmatplotlib.use('Agg')\nimport matplotlib.pyplot as plt\n"
                     "from matplotlib import pyplot\n")
    assert sorted(_global_matplotlib_uses(probe)) == ["matplotlib.pyplot", "matplotlib.pyplot", "matplotlib.use"]


def _check():
    t = np.linspace(0, 0.5, 50)
    summary = {"held": 1, "vertices": 2, "controls_slipped": {"friction x 0.5": 2}}
    return SimpleNamespace(vertices=[{"held": True}, {"held": False}],
                           trajectories={0: (t, 1e-8 * t), 1: (t, 1e-2 * t), "friction x 0.5": (t, 0.1 * t)},
                           controls={"friction x 0.5": {}}, settings=SimpleNamespace(ramp=0.2),
                           summary=lambda: summary)


def test_the_figure_shows_every_run_the_threshold_and_the_ramp(tmp_path):
    backend = matplotlib.get_backend()
    fig = physics_figure(_check(), "prism", 1e-3)
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["W_R vertices, nominal run: held", "W_R vertices, nominal run: slipped",
                      "control at vertex 0: friction x 0.5", "hold threshold 0.001", "end of the ramp"]
    assert ax.get_yscale() == "log" and "1/2 vertices held" in ax.get_title()
    path = plot_physics(tmp_path / "physics.png", _check(), "prism", 1e-3)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and [p.name for p in tmp_path.iterdir()] == ["physics.png"]
    assert matplotlib.get_backend() == backend  # nothing global changed
