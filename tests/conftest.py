"""Fixtures shared by every test folder. Plain helpers and constants (``make_problem``, ``write_square``,
``one_error_line``, ...) are in tests/helpers.py: tests import them from there, never from this file."""

import textwrap

import numpy as np
import pytest
import trimesh

from rexfs.collision import Rules, Scene, Table
from rexfs.robots.chain import load_urdf

from helpers import FINGER, SQUARE_SWEEP, write_square


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def solver_status(monkeypatch):
    """``solver_status(raw, from_call=1)``: from that SDP call on, clarabel's answer is reported as
    ``raw`` (translated by the adapter's status map: numerical_failure, or inexact for AlmostSolved),
    the solution itself kept -- a solver that fails or stalls."""
    from rexfs.solvers import clarabel_conic

    def install(raw: str, from_call: int = 1):
        real = clarabel_conic.solve
        calls = []

        def fake(*args, **kwargs):
            calls.append(1)
            sol = real(*args, **kwargs)
            if len(calls) >= from_call:
                sol.status, sol.raw_status = clarabel_conic.STATUS.get(raw, "numerical_failure"), raw
            return sol

        monkeypatch.setattr(clarabel_conic, "solve", fake)

    return install


@pytest.fixture
def square_case(tmp_path):
    """The square's config (``case.toml``, its ``cands.csv``) and a 2-run sweep over it (``sweep.toml``)."""
    path = write_square(tmp_path)
    (tmp_path / "sweep.toml").write_text(textwrap.dedent(SQUARE_SWEEP))
    return path


# ---- the collision tests' small robot and scene: the two-link finger of helpers.FINGER above a box
@pytest.fixture
def finger(tmp_path):
    path = tmp_path / "finger.urdf"
    path.write_text(FINGER)
    return load_urdf(path)


@pytest.fixture
def block_scene():
    """A 10 x 10 x 4 cm block whose top is 2 cm below the finger's base, on a table at z = -0.1."""
    mesh = trimesh.creation.box([0.1, 0.1, 0.04])
    mesh.apply_translation([0.1, 0.0, -0.04])
    return Scene.from_pieces([mesh.vertices], np.eye(3), np.zeros(3), table=Table(np.array([0.0, 0, 1]), -0.1),
                             mesh=mesh)


@pytest.fixture
def rules():
    return Rules(clearance=0.001, tip_depth=0.002, tips=("tip",))
