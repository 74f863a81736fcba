"""The QP adapter for :class:`~rexfs.solvers.quadratic.QPProblem` ``min 1/2 x'Px + q'x  s.t.  A x = b,
G x <= h``: the only module that imports qpsolvers and osqp. Registered as the QP backend
``"qpsolvers"`` (:data:`rexfs.solvers.QP_BACKENDS`): callers solve through :func:`rexfs.solvers.solve_qp`
and :func:`rexfs.solvers.qp_template`, never naming this module.

* :func:`solve` -- one solve through **qpsolvers** with any of its installed solvers, chosen by
  name (:func:`installed`); qpsolvers is itself the registry of QP solvers (its
  ``available_solvers`` / ``solve_function``), so rexfs keeps none of its own below this backend.
* :class:`OsqpTemplate` (``Template``) -- a program of fixed matrices re-solved with a new ``b`` (a controller's
  tick): one ``osqp.OSQP`` object set up (and its KKT matrix factored) once, then ``update(l=, u=)``
  and ``solve()``, warm-started from the previous primal-dual iterate (osqp's ``warm_starting``).
  qpsolvers cannot keep a solver across calls: ``qpsolvers.solve_problem`` builds a fresh backend
  object on every call (its osqp adapter runs ``OSQP()``, ``setup`` -- the factorization -- and
  ``solve`` each time; ``initvals`` only seeds the primal), hence osqp directly here.

Statuses (:mod:`rexfs.solvers.status`): ``optimal`` when the backend says solved, else
``numerical_failure`` with the backend's own word in ``raw_status``. Neither path says
``infeasible``: qpsolvers has no backend-independent infeasibility status, and the caller proves
infeasibility with its own linear program (:func:`rexfs.solvers.solve_lp`), whatever the backend.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from .quadratic import DEFAULT_QP, QPProblem, QPSolution
from .status import NUMERICAL_FAILURE, OPTIMAL

__all__ = ["DEFAULT_QP", "OSQP_SETTINGS", "installed", "check_solver", "solve", "solve_qp", "OsqpTemplate", "Template",
           "QpSolution"]

# osqp near full accuracy (its defaults, 1e-3, are a first-order method's); polishing then solves the
# active set's KKT system, so the forces balance the wrench to ~1e-9 relative
OSQP_SETTINGS = {"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True, "max_iter": 20000, "verbose": False}


QpSolution = QPSolution  # the name this module's solutions had


def installed() -> list[str]:
    """The qpsolvers backends installed here (``qpsolvers.available_solvers``)."""
    import qpsolvers

    return list(qpsolvers.available_solvers)


def check_solver(name: str, field: str = "solver") -> None:
    """InputError (one line, listing the installed backends) unless ``name`` is one of them."""
    if name not in installed():
        raise InputError(f"unknown or uninstalled QP solver {name!r}; installed: {', '.join(installed())}", field=field)


def solve(problem: QPProblem, *, solver: str = DEFAULT_QP, settings: dict | None = None) -> QPSolution:
    """One QP through ``qpsolvers.solve_problem`` with the installed solver ``solver``; ``settings``:
    that solver's own options (osqp's default to :data:`OSQP_SETTINGS`)."""
    import qpsolvers

    check_solver(solver)
    options = {**(OSQP_SETTINGS if solver == "osqp" else {}), **(settings or {})}
    p = problem
    n, k = p.P.shape[0], p.G.shape[0]
    problem = qpsolvers.Problem(sp.csc_matrix(p.P), np.zeros(n) if p.q is None else np.asarray(p.q, float),
                                G=sp.csc_matrix(p.G), h=np.zeros(k) if p.h is None else np.asarray(p.h, float),
                                A=sp.csc_matrix(p.A), b=np.asarray(p.b, float))
    with warnings.catch_warnings():  # a backend that fails warns; its status is what we report
        warnings.simplefilter("ignore")
        sol = qpsolvers.solve_problem(problem, solver=solver, **options)
    raw = str(sol.extras.get("status", ""))
    if not sol.found or sol.x is None or not np.isfinite(sol.x).all():
        return QPSolution(NUMERICAL_FAILURE, None, raw)
    return QPSolution(OPTIMAL, np.asarray(sol.x, float), raw)


def solve_qp(P, A, b, G, *, solver: str = DEFAULT_QP, settings: dict | None = None) -> QPSolution:
    """``min 1/2 x'Px  s.t.  A x = b, G x <= 0`` (:func:`solve` of that :class:`QPProblem`)."""
    return solve(QPProblem(P, A, b, G), solver=solver, settings=settings)


class OsqpTemplate:
    """``min 1/2 x'Px  s.t.  A x = b, G x <= 0`` with only ``b`` changing between solves (module
    docstring). osqp's form ``l <= [A; G] x <= u``: the balance rows have ``l = u = b`` (osqp gives
    every ``l = u`` row a larger step size), the cone rows ``(-inf, 0]``."""

    def __init__(self, P, A, G, *, settings: dict | None = None):
        import osqp

        self._eq = A.shape[0]
        self._l = np.concatenate([np.zeros(self._eq), np.full(G.shape[0], -np.inf)])
        self._u = np.zeros(self._eq + G.shape[0])
        settings = {**OSQP_SETTINGS, **(settings or {})}
        self._eps = settings["eps_abs"]
        self.full_tolerance = OSQP_SETTINGS["eps_abs"]  # osqp near full accuracy, whatever the template's own
        self._solver = osqp.OSQP()
        self._solver.setup(P=sp.triu(sp.csc_matrix(P), format="csc"), q=np.zeros(P.shape[0]),
                           A=sp.vstack([sp.csc_matrix(A), sp.csc_matrix(G)], format="csc"), l=self._l, u=self._u,
                           **settings)
        self._solved = osqp.SolverStatus.OSQP_SOLVED

    def solve(self, b, *, eps: float | None = None) -> QPSolution:
        """Solve with the balance ``b``, from the previous solution (osqp's warm start); ``eps``: this
        solve's tolerance (eps_abs = eps_rel) instead of the template's."""
        self._l[: self._eq] = self._u[: self._eq] = b
        self._solver.update(l=self._l, u=self._u)
        if eps is not None:
            self._solver.update_settings(eps_abs=eps, eps_rel=eps)
        res = self._solver.solve(raise_error=False)
        if eps is not None:
            self._solver.update_settings(eps_abs=self._eps, eps_rel=self._eps)
        info = res.info
        if info.status_val != self._solved or not np.isfinite(res.x).all():
            return QPSolution(NUMERICAL_FAILURE, None, str(info.status), int(info.iter))
        return QPSolution(OPTIMAL, res.x, str(info.status), int(info.iter))


Template = OsqpTemplate  # the registry's name for a backend's re-solved program (rexfs.solvers.qp_template)
