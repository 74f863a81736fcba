"""The solver seam: the only package that imports a solver backend.

* :mod:`.conic`: a conic program described once (neutral cones, :class:`~.conic.ConicProblem`) and
  what comes back (:class:`~.conic.Solution`);
* :mod:`.clarabel_conic`: the clarabel adapter (one-shot solves and the in-place re-solved template);
* :mod:`.highs_lp`: the HiGHS adapter for linear programs (through ``scipy.optimize.linprog``);
* :mod:`.qp`: quadratic programs through qpsolvers (any installed backend by name) and osqp's
  warm-started template (the forces of :mod:`rexfs.control`);
* :mod:`.status`: the statuses every adapter translates its backend's into, once.

Conic backends are a registry (:data:`CONIC_BACKENDS`, name -> adapter module, imported on first
use): callers solve through :func:`solve_conic` and :func:`conic_template`, never naming a backend
module. An adapter module provides ``solve(problem, *, settings=None, accept_inexact=False) ->
Solution`` and ``Template(q, rows, cols, vals, shape, b, cones, settings=None)`` with
``update(A=, b=, q=)`` and ``solve() -> Solution``. ``settings`` are the backend's own overrides.
"""

from __future__ import annotations

import importlib

__all__ = ["CONIC_BACKENDS", "DEFAULT_CONIC", "conic_backend", "solve_conic", "conic_template"]

CONIC_BACKENDS = {"clarabel": "clarabel_conic"}  # name -> module of rexfs.solvers
DEFAULT_CONIC = "clarabel"


def conic_backend(name: str = DEFAULT_CONIC):
    """The adapter module registered as ``name`` (imported on first use: clarabel loads in ~0.1 s)."""
    if name not in CONIC_BACKENDS:
        raise ValueError(f"unknown conic backend {name!r} (registered: {', '.join(CONIC_BACKENDS)})")
    return importlib.import_module(f".{CONIC_BACKENDS[name]}", __name__)


def solve_conic(problem, *, backend: str = DEFAULT_CONIC, **options):
    """Solve a :class:`~.conic.ConicProblem` once with ``backend`` (its retries included)."""
    return conic_backend(backend).solve(problem, **options)


def conic_template(*args, backend: str = DEFAULT_CONIC, **options):
    """A conic program of fixed sparsity re-solved in place with new data (the search's hot path)."""
    return conic_backend(backend).Template(*args, **options)
