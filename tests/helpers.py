"""Shared test helpers (plain functions and constants, no fixtures): random convex problems, a small 2D
square case for CLI tests, the one-line error check, and the collision tests' two-link finger URDF.

Tests import it as ``from helpers import ...`` from any folder under tests/: pytest's default "prepend"
import mode puts tests/ on ``sys.path`` when it loads tests/conftest.py (there are no ``__init__.py`` files).
The fixtures built on these live in tests/conftest.py."""

import textwrap

import numpy as np

from rexfs import Candidates, ContactModel, GraspProblem
from rexfs import wrench_set as ws


def random_convex_candidates(rng, n, dim, mu=0.4):
    """Points on a random ellipse/ellipsoid with exact outward normals (a convex object)."""
    axes = rng.uniform(0.7, 1.5, dim)
    x = rng.normal(size=(n, dim))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    p = x * axes
    nrm = p / axes**2
    return Candidates(p, nrm, mu if np.isscalar(mu) else mu)


def random_wrench_set(rng, dim, l, scale=0.3, origin_inside=True):
    D = 3 if dim == 2 else 6
    v = rng.normal(size=(l, D)) * scale
    if origin_inside:
        v = np.vstack([v, -v])
    return ws.from_vertices(v)


def make_problem(rng, n, dim, m, l=4, mu=0.4, contact="point", torsional_mu=0.0, origin_inside=True):
    c = random_convex_candidates(rng, n, dim, mu)
    W = random_wrench_set(rng, dim, l, origin_inside=origin_inside)
    return GraspProblem(c, W, m, ContactModel(contact, torsional_mu, edges=8))


def balanced_wrench(p, idx, rng):
    """A wrench the combination ``idx`` balances by pushing along its normals (feasible by construction)."""
    from rexfs.problem.grasp_map import grasp_matrices

    Gn = np.einsum("mDd,md->mD", grasp_matrices(p.candidates.points[idx], p.wrench_set.origin),
                   -p.candidates.normals[idx])
    return -rng.uniform(0.1, 1.0, len(idx)) @ Gn


# A small 2D case for CLI tests: six candidates on a square, three W_R vertices, 3 fingers.
SQUARE_CSV = "x,y,nx,ny\n-1,0,-1,0\n1,0,1,0\n0,1,0,1\n0,-1,0,-1\n1,0.5,1,0\n-1,-0.5,-1,0\n"
SQUARE_CONFIG = """
name = "square"
[candidates]
file = "cands.csv"
[task]
vertices = [[0.1, 0.0, 0.02], [-0.1, 0.0, -0.02], [0.0, -0.2, 0.0]]
[grasp]
fingers = 3
mu = 0.3
[search]
method = "auto"
progress = false
"""


def write_square(tmp_path, config=SQUARE_CONFIG, csv=SQUARE_CSV, name="case.toml"):
    """``cands.csv`` and the config (text or raw bytes) in ``tmp_path``; returns the config's path."""
    cands = tmp_path / "cands.csv"
    cands.write_text(csv) if isinstance(csv, str) else cands.write_bytes(csv)
    cfg = tmp_path / name
    cfg.write_bytes(config) if isinstance(config, bytes) else cfg.write_text(textwrap.dedent(config))
    return cfg


SQUARE_SWEEP = """
base = "case.toml"
[grid]
"grasp.mu" = [0.3, 0.4]
"""


def one_error_line(capsys, *words) -> str:
    """The one stderr line of a refused command: ``rexfs: error: ...`` holding every one of ``words``."""
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("rexfs: error: ") and "Traceback" not in err[0]
    for w in words:
        assert w in err[0], err[0]
    return err[0]


# ---- the collision tests' small robot: a two-link finger (boxes, a sphere tip)
FINGER = """<robot name="finger">
  <link name="base"/>
  <link name="proximal"><collision><origin xyz="0.05 0 0"/><geometry><box size="0.1 0.02 0.02"/></geometry>
    </collision></link>
  <link name="distal"><collision><origin xyz="0.03 0 0"/><geometry><box size="0.06 0.02 0.02"/></geometry>
    </collision></link>
  <link name="tip"><collision><geometry><sphere radius="0.01"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="proximal"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="proximal"/><child link="distal"/><origin xyz="0.1 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="t" type="fixed"><parent link="distal"/><child link="tip"/><origin xyz="0.06 0 0"/></joint>
</robot>
"""
