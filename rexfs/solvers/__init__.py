"""The solver seam: the only package that imports a solver backend.

Each kind of program is described once, neutrally, and solved by a backend chosen by name:

* :mod:`.conic`: a conic program (neutral cones, :class:`~.conic.ConicProblem`) and what comes back
  (:class:`~.conic.Solution`); adapter :mod:`.clarabel_conic` (one-shot solves and the in-place
  re-solved template);
* :mod:`.lp`: a linear program (:class:`~.lp.LPProblem`, :class:`~.lp.LPSolution`); adapter
  :mod:`.highs_lp` (HiGHS through ``scipy.optimize.linprog``);
* :mod:`.quadratic`: a quadratic program (:class:`~.quadratic.QPProblem`, :class:`~.quadratic.QPSolution`);
  adapter :mod:`.qp` (qpsolvers, any installed solver by name, and osqp's warm-started template: the
  forces of :mod:`rexfs.control`);
* :mod:`.status`: the statuses every adapter translates its backend's into, once.

Backends are registries, name -> adapter module of this package, imported on first use
(:data:`CONIC_BACKENDS`, :data:`LP_BACKENDS`, :data:`QP_BACKENDS`): callers solve through
:func:`solve_conic` / :func:`conic_template`, :func:`solve_lp`, :func:`solve_qp` / :func:`qp_template`
and import only this package and its neutral modules, never an adapter (a test checks it), so a new
backend is one module plus one registry entry. An adapter module provides:

* conic: ``solve(problem, *, settings=None, accept_inexact=False) -> Solution`` and
  ``Template(q, rows, cols, vals, shape, b, cones, settings=None)`` with ``update(A=, b=, q=)`` and
  ``solve() -> Solution``;
* LP: ``solve(problem) -> LPSolution``;
* QP: ``solve(problem, *, solver, settings=None) -> QPSolution``, ``installed()`` (the solver names it
  takes), ``check_solver(name, field)`` and ``Template(P, A, G, settings=None)`` (``A x = b, G x <= 0``
  with only ``b`` changing) with ``solve(b, *, eps=None) -> QPSolution`` and ``full_tolerance``.

``settings`` are the backend's own overrides.
"""

from __future__ import annotations

import importlib

from .lp import LPProblem, LPSolution
from .quadratic import DEFAULT_QP, QPProblem, QPSolution

__all__ = ["CONIC_BACKENDS", "DEFAULT_CONIC", "conic_backend", "solve_conic", "conic_template",
           "LP_BACKENDS", "DEFAULT_LP", "LPProblem", "LPSolution", "lp_backend", "solve_lp",
           "QP_BACKENDS", "DEFAULT_QP_BACKEND", "DEFAULT_QP", "QPProblem", "QPSolution", "qp_backend", "solve_qp",
           "qp_template", "qp_solvers", "check_qp_solver"]

CONIC_BACKENDS = {"clarabel": "clarabel_conic"}  # name -> module of rexfs.solvers
DEFAULT_CONIC = "clarabel"
LP_BACKENDS = {"highs": "highs_lp"}
DEFAULT_LP = "highs"
QP_BACKENDS = {"qpsolvers": "qp"}
DEFAULT_QP_BACKEND = "qpsolvers"


def _backend(registry: dict, kind: str, name: str):
    if name not in registry:
        raise ValueError(f"unknown {kind} backend {name!r} (registered: {', '.join(registry)})")
    return importlib.import_module(f".{registry[name]}", __name__)


def conic_backend(name: str = DEFAULT_CONIC):
    """The adapter module registered as ``name`` (imported on first use: clarabel loads in ~0.1 s)."""
    return _backend(CONIC_BACKENDS, "conic", name)


def solve_conic(problem, *, backend: str = DEFAULT_CONIC, **options):
    """Solve a :class:`~.conic.ConicProblem` once with ``backend`` (its retries included)."""
    return conic_backend(backend).solve(problem, **options)


def conic_template(*args, backend: str = DEFAULT_CONIC, **options):
    """A conic program of fixed sparsity re-solved in place with new data (the search's hot path)."""
    return conic_backend(backend).Template(*args, **options)


def lp_backend(name: str = DEFAULT_LP):
    """The LP adapter module registered as ``name`` (imported on first use)."""
    return _backend(LP_BACKENDS, "LP", name)


def solve_lp(problem: LPProblem, *, backend: str = DEFAULT_LP, **options) -> LPSolution:
    """Solve an :class:`~.lp.LPProblem` with ``backend`` (its retries included)."""
    return lp_backend(backend).solve(problem, **options)


def qp_backend(name: str = DEFAULT_QP_BACKEND):
    """The QP adapter module registered as ``name`` (imported on first use)."""
    return _backend(QP_BACKENDS, "QP", name)


def solve_qp(problem: QPProblem, *, solver: str = DEFAULT_QP, backend: str = DEFAULT_QP_BACKEND,
             **options) -> QPSolution:
    """Solve a :class:`~.quadratic.QPProblem` once with ``backend``'s solver ``solver`` (qpsolvers':
    any installed one, :func:`qp_solvers`); ``settings``: that solver's own options."""
    return qp_backend(backend).solve(problem, solver=solver, **options)


def qp_template(P, A, G, *, backend: str = DEFAULT_QP_BACKEND, **options):
    """``min 1/2 x'Px  s.t.  A x = b, G x <= 0`` set up once and re-solved with a new ``b`` (a controller's
    tick): the backend's ``Template``."""
    return qp_backend(backend).Template(P, A, G, **options)


def qp_solvers(backend: str = DEFAULT_QP_BACKEND) -> list[str]:
    """The solver names ``backend`` takes here (qpsolvers': those installed)."""
    return qp_backend(backend).installed()


def check_qp_solver(name: str, field: str = "solver", backend: str = DEFAULT_QP_BACKEND) -> None:
    """InputError (one line, naming ``field`` and listing :func:`qp_solvers`) unless ``name`` is one."""
    qp_backend(backend).check_solver(name, field=field)
