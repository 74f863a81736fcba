"""Contact models (rexfs.problem.contacts): the registry, each model's search rows, generators and
support value against its own independent (verifier) definition, and a model added by a test alone
running end to end: config -> fast search -> rexfs verify."""

from __future__ import annotations

import importlib
import inspect
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import nnls

import rexfs
from rexfs.cli import main
from rexfs.errors import InputError
from rexfs.exit_codes import BAD_INPUT
from rexfs.problem.contacts import (CONTACT_MODELS, ConeRows, ContactModel, Frictionless, PointContact, SoftFinger,
                                    register)
from rexfs.problem.contacts.base import FITS
from rexfs.problem.grasp_map import local_frames
from rexfs.search.verify import verify_dir

from helpers import SQUARE_CONFIG, write_square

PACKAGE = Path(rexfs.__file__).parent / "problem" / "contacts"


@dataclass(frozen=True)
class Rough(ContactModel):
    """Infinite friction, a model only this test knows: any push, ``c_n >= 0`` (a half-space cone)."""

    kind: str = "rough"

    def cone_rows(self, dim):
        const = np.zeros((1, 1 + dim))
        const[0, 1] = 1.0
        return ConeRows("nonneg", const, np.zeros_like(const))

    def generators(self, mu, dim, fit):
        e = np.eye(dim)
        return np.hstack([e[:, :1], e[:, 1:], -e[:, 1:]])  # n_in and +-t: the half-space exactly

    def support(self, g, n_in, mu, y_moment):
        gn = np.einsum("nkd,nd->nk", g, n_in)
        gsq = np.einsum("nkd,nkd->nk", g, g)
        return np.sqrt(np.where(gn >= 0, gsq, np.maximum(gsq - gn * gn, 0.0)))

    def verifier_violation(self, forces, torsions, normals, mu):
        return (forces * normals).sum(1)

    def verifier_support(self, g, axis, mu, y_moment):
        return np.linalg.norm(g - np.minimum(g @ axis, 0.0)[:, None] * axis, axis=1)

    def verifier_cones(self, n_in, mu):
        return [("nonneg", n_in[None, :], np.zeros(1))]


@pytest.fixture
def rough():
    register(Rough)
    yield Rough
    CONTACT_MODELS.pop(Rough.kind)


BUILT_IN = {"point": PointContact, "frictionless": Frictionless, "soft": SoftFinger}
CASES = [("point", 2), ("point", 3), ("frictionless", 2), ("frictionless", 3), ("soft", 3), ("rough", 2), ("rough", 3)]


def test_the_registry_lists_every_model_module():
    assert CONTACT_MODELS == BUILT_IN
    for f in sorted(PACKAGE.glob("*.py")):
        if f.stem == "base" or f.stem.startswith("_"):  # the shared base, private helpers (_compiled)
            continue
        module = importlib.import_module(f"rexfs.problem.contacts.{f.stem}")
        models = [c for _, c in inspect.getmembers(module, inspect.isclass)
                  if issubclass(c, ContactModel) and c.__module__ == module.__name__]
        assert models and all(CONTACT_MODELS.get(c.kind) is c for c in models), f.name
    for kind, cls in BUILT_IN.items():
        model = ContactModel(kind, 0.05, 8)
        assert type(model) is cls and model.kind == kind and model == cls(torsional_mu=0.05, edges=8)


def test_unknown_model_name_in_a_config_is_one_line_naming_the_field(tmp_path, capsys):
    cfg = write_square(tmp_path, SQUARE_CONFIG.replace("mu = 0.3", 'mu = 0.3\ncontact = "sticky"'))
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == BAD_INPUT
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "grasp.contact" in lines[0] and "sticky" in lines[0], lines
    with pytest.raises(InputError, match="grasp.contact"):
        ContactModel("sticky")


def _margin(cone: str, s: np.ndarray) -> float:
    """How far ``s`` lies inside ``cone`` (negative: outside)."""
    if cone == "zero":
        return -float(np.abs(s).max())
    if cone == "nonneg":
        return float(s.min())
    return float(s[0] - np.linalg.norm(s[1:]))


def _samples(rng, model, dim, count=300):
    """Random (mu, outward normal, local variables c) with about half of them inside the cone."""
    k = model.size(dim)
    for _ in range(count):
        mu = rng.uniform(0.1, 1.5)
        normal = rng.normal(size=dim)
        normal /= np.linalg.norm(normal)
        c = rng.normal(size=k)
        c[0] = abs(c[0]) * rng.choice([-0.2, 1.0, 3.0])
        c[1:] *= mu
        c[model.force_size(dim):] *= model.torsional_mu  # the torsion's scale
        yield mu, normal, c


def _world(model, dim, normal, c):
    """(force (d,), torsion or None) on the object from local variables, by the local frame."""
    R = local_frames(normal[None, :])[0]
    kf = model.force_size(dim)
    return R[:, :kf] @ c[:kf], (c[kf] if model.torsion else None)


@pytest.mark.parametrize("kind,dim", CASES)
def test_rows_and_generators_agree_with_the_models_own_membership(rough, rng, kind, dim):
    model = ContactModel(kind, 0.05, 8)
    checked = 0
    for mu, normal, c in _samples(rng, model, dim):
        f, tau = _world(model, dim, normal, c)
        rows = model.cone_rows(dim)
        margin = _margin(rows.cone, (rows.const + mu * rows.per_mu) @ np.concatenate([[0.0], c]))
        if abs(margin) < 1e-6:
            continue  # on the boundary: either answer is right
        inside = margin > 0
        violation = model.verifier_violation(f[None], None if tau is None else np.array([tau]), normal[None],
                                             np.array([mu]))[0]
        assert (violation <= 1e-12) == inside
        verifier = min(_margin(cone, F @ f + (0.0 if tau is None else T * tau))
                       for cone, F, T in model.verifier_cones(-normal, mu))
        assert (verifier >= -1e-12) == inside
        if inside:  # |f| <= phi by the norm rows, on both sides of phi = |f|
            fnorm = np.linalg.norm(c[: model.force_size(dim)])
            norm = model.norm_rows(dim)
            for phi, ok in ((fnorm * 1.01, True), (fnorm * 0.99, False)):
                x = np.concatenate([[phi], c])
                assert (_margin(norm.cone, (norm.const + mu * norm.per_mu) @ x) >= 0) == ok
            # the circumscribed cone contains the exact one
            _, residual = nnls(model.generators(mu, dim, "circumscribed"), c)
            assert residual <= 1e-8 * np.linalg.norm(c)
        checked += inside
    assert checked > 50
    normal = np.eye(dim)[0]
    for mu in (0.1, 0.7):  # the inscribed cone lies inside the exact one (its edges do)
        for gen in model.generators(mu, dim, "inscribed").T:
            assert np.linalg.norm(gen) == pytest.approx(1.0)
            f, tau = _world(model, dim, normal, gen)
            tau = None if tau is None else np.array([tau])
            assert model.verifier_violation(f[None], tau, normal[None], np.array([mu]))[0] <= 1e-12
    for fit in FITS:
        assert model.generators(0.5, dim, fit).shape[0] == model.size(dim)


@pytest.mark.parametrize("kind,dim", CASES)
def test_support_value_agrees_with_the_verifiers_and_bounds_every_cone_force(rough, rng, kind, dim):
    model = ContactModel(kind, 0.05, 8)
    n, K, D = 5, 40, 3 if dim == 2 else 6
    normals = rng.normal(size=(n, dim))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    mu = rng.uniform(0.1, 1.5, n)
    g = rng.normal(size=(n, K, dim))
    ym = rng.normal(size=(K, D - dim))
    sig = model.support(g, -normals, mu, ym)
    for i in range(n):
        np.testing.assert_allclose(sig[i], model.verifier_support(g[i], -normals[i], mu[i], ym), rtol=1e-9,
                                   atol=1e-12)
    # no unit force of the cone does better than sigma (torsion: |tau| <= mu_t f_n <= mu_t)
    for mu_i, normal, c in _samples(rng, model, dim, 200):
        f, tau = _world(model, dim, normal, c)
        tau_arr = None if tau is None else np.array([tau])
        if model.verifier_violation(f[None], tau_arr, normal[None], np.array([mu_i]))[0] > 0:
            continue
        scale = np.linalg.norm(f)
        if scale == 0:
            continue
        value = g[0] @ (f / scale) + (0.0 if tau is None else (ym @ -normal) * tau / scale)
        bound = model.support(g[:1], -normal[None], np.array([mu_i]), ym)[0]
        assert (value <= bound + 1e-9).all()


def test_a_model_registered_by_a_test_runs_end_to_end(rough, tmp_path, capsys):
    cfg = write_square(tmp_path, SQUARE_CONFIG.replace("mu = 0.3", 'mu = 0.3\ncontact = "rough"'))
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "optimal" and result["problem"]["contact_model"] == "rough"
    report = verify_dir(out)
    assert report.ok, report.problems
    problem = rexfs.load_problem(cfg)
    assert isinstance(problem.contact, Rough)
    for method in ("exhaustive", "paper"):
        assert rexfs.solve(problem, method).rho == pytest.approx(result["rho"], rel=1e-6)
    point = rexfs.load_problem(write_square(tmp_path, SQUARE_CONFIG, name="point.toml"))
    assert result["rho"] <= rexfs.solve(point).rho * (1 + 1e-9)  # a larger cone never needs more force


@pytest.mark.parametrize("d", [2, 3])
def test_compiled_point_support_is_the_numpy_formula(d):
    """PointContact.support (compiled, rexfs/problem/contacts/_compiled.py) against its numpy formula
    written out, to rounding (the sums' order differs from einsum's): g inside the cone, outside it,
    behind it and zero."""
    rng = np.random.default_rng(3)
    n, K = 40, 9
    n_in = rng.normal(size=(n, d))
    n_in /= np.linalg.norm(n_in, axis=1)[:, None]
    mu = rng.uniform(0.1, 1.5, n)
    g = rng.normal(size=(n, K, d))
    g[:, 0] = 3 * n_in  # on the axis: inside
    g[:, 1] = -n_in  # behind: 0
    g[:, 2] = 0.0
    gn = np.einsum("nkd,nd->nk", g, n_in)
    gsq = np.einsum("nkd,nkd->nk", g, g)
    gt = np.sqrt(np.maximum(gsq - gn * gn, 0.0))
    m = mu[:, None]
    ref = np.where(gt <= m * gn, np.sqrt(gsq), np.maximum(0.0, (gn + m * gt) / np.sqrt(1.0 + m * m)))
    out = PointContact().support(g, n_in, mu, np.zeros((K, 1)))
    np.testing.assert_allclose(out, ref, rtol=1e-14, atol=0)
    assert np.allclose(out[:, 0], 3, rtol=1e-14) and (out[:, 1:3] == 0).all()
    assert (out[:, 3:] > 0).any() and (out[:, 3:] == 0).any()  # both sides of the cone's dual met
