"""Clarabel adapter: the one module that knows clarabel's cones, settings and statuses.

:func:`solve` solves a :class:`~rexfs.solvers.conic.ConicProblem` once; :class:`ClarabelTemplate`
keeps one clarabel solver for a fixed sparsity pattern and re-solves it in place with new data (the
search's hot path: the setup is paid once per structure, not once per solve).

Statuses (:data:`STATUS`, the one translation): ``Solved`` -> optimal; ``PrimalInfeasible`` ->
infeasible (the dual ray ``z`` is kept: it is the Farkas certificate); ``AlmostSolved`` -> inexact;
``AlmostPrimalInfeasible`` -> inexact_infeasible; anything else -> numerical_failure.

Retries: an attempt that ends neither optimal nor infeasible (nor inexact, when the caller accepts
inexact answers: ``accept_inexact``) is solved again on a freshly built solver, at most twice; the
status is the last attempt's.

* :func:`solve` (:data:`RETRIES`): without equilibration and ``max_iter = 500``, then with
  equilibration and ``max_iter = 500``. Measured on the reachability map: most NumericalError /
  InsufficientProgress stops of the IK relaxations near the workspace boundary end
  PrimalInfeasible once equilibration is off.
* :class:`ClarabelTemplate` (:data:`TEMPLATE_RETRIES`): the same settings (an updated solver can
  inherit a bad scaling), then stricter ones (``max_iter = 400``, static regularization ``1e-7``,
  gap tolerances ``1e-9``); the persistent solver is rebuilt on the next solve.

``settings``: clarabel ``DefaultSettings`` overrides (names as clarabel spells them); verbose is
always off, and a template keeps presolve off and explicit zeros (required for in-place updates).
"""

from __future__ import annotations

import clarabel
import numpy as np
import scipy.sparse as sp

from .conic import ConicProblem, Nonnegative, PSDTriangle, SecondOrder, Solution, Zero
from .status import INEXACT, INEXACT_INFEASIBLE, INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL

__all__ = ["STATUS", "RETRIES", "TEMPLATE_RETRIES", "solve", "ClarabelTemplate", "Template"]

STATUS = {"Solved": OPTIMAL, "PrimalInfeasible": INFEASIBLE, "AlmostSolved": INEXACT,
          "AlmostPrimalInfeasible": INEXACT_INFEASIBLE}
RETRIES = ({"equilibrate_enable": False, "max_iter": 500}, {"max_iter": 500})
TEMPLATE_RETRIES = ({}, {"max_iter": 400, "static_regularization_constant": 1e-7, "tol_gap_abs": 1e-9,
                         "tol_gap_rel": 1e-9})
TEMPLATE_SETTINGS = {"presolve_enable": False, "input_sparse_dropzeros": False}  # required for data updates
_FINAL = (OPTIMAL, INFEASIBLE)  # statuses that end the retries
_FINAL_INEXACT = (OPTIMAL, INFEASIBLE, INEXACT)

_CONES = {
    Zero: lambda c: clarabel.ZeroConeT(c.dim),
    Nonnegative: lambda c: clarabel.NonnegativeConeT(c.dim),
    SecondOrder: lambda c: clarabel.SecondOrderConeT(c.dim),
    PSDTriangle: lambda c: clarabel.PSDTriangleConeT(c.n),
}


def _cones(cones) -> list:
    try:
        return [_CONES[type(c)](c) for c in cones]
    except KeyError as e:
        raise ValueError(f"clarabel has no cone for {e.args[0].__name__}") from None


def _settings(overrides: dict) -> "clarabel.DefaultSettings":
    s = clarabel.DefaultSettings()
    s.verbose = False
    for key, value in overrides.items():
        setattr(s, key, value)
    return s


def _attempts(sol, build, retries, accept_inexact: bool) -> Solution:
    """Translate clarabel's answer ``sol``; retry on ``build(overrides)`` solvers while it is unsolved."""
    final = _FINAL_INEXACT if accept_inexact else _FINAL
    raw = str(sol.status)
    status = STATUS.get(raw, NUMERICAL_FAILURE)
    retried = False
    for overrides in retries:
        if status in final:
            break
        retried = True
        sol = build(overrides).solve()
        raw = str(sol.status)
        status = STATUS.get(raw, NUMERICAL_FAILURE)
    value = float(sol.obj_val) if status in (OPTIMAL, INEXACT) else (np.inf if status == INFEASIBLE else np.nan)
    return Solution(status, value, sol.iterations, sol.solve_time, raw, retried, sol)


def solve(problem: ConicProblem, *, settings: dict | None = None, accept_inexact: bool = False) -> Solution:
    """Solve ``problem`` on a fresh clarabel solver, with up to two retries (:data:`RETRIES`)."""
    K = _cones(problem.cones)
    base = dict(settings or {})

    def build(overrides):
        return clarabel.DefaultSolver(problem.P, problem.q, problem.A, problem.b, K, _settings({**base, **overrides}))

    return _attempts(build({}).solve(), build, RETRIES, accept_inexact)


class ClarabelTemplate:
    """A conic program whose ``A`` values (same pattern), ``b`` and ``q`` change between solves.

    ``rows, cols, vals`` give ``A``'s entries in any order (explicit zeros allowed; no duplicates);
    ``update(A=...)`` takes new values in that *entry* order (``perm`` maps it to clarabel's CSC
    order). The clarabel solver is built on the first :meth:`solve` and updated in place afterwards.
    """

    def __init__(self, q, rows, cols, vals, shape, b, cones, settings: dict | None = None):
        self.q = np.asarray(q, float)
        self.cones = tuple(cones)
        self.shape = shape
        rows = np.asarray(rows)
        cols = np.asarray(cols)
        order = np.lexsort((rows, cols))  # CSC: column-major, rows ascending
        if len(np.unique(cols[order] * shape[0] + rows[order])) != len(order):
            raise ValueError("duplicate entries in conic template")
        self._perm = order
        self._indices = rows[order].astype(np.int64)
        counts = np.bincount(cols, minlength=shape[1])
        self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self._vals = np.asarray(vals, float)[order]
        self.b = np.asarray(b, float).copy()
        self._settings = {**TEMPLATE_SETTINGS, **(settings or {})}
        self._P = sp.csc_matrix((shape[1], shape[1]))
        self._q_changed = False
        self._solver = None

    def __getstate__(self):  # clarabel objects do not pickle; rebuilt on the next solve
        return self.__dict__ | {"_solver": None}

    def update(self, *, A=None, b=None, q=None) -> None:
        """New entry values of ``A`` (entry order), right-hand side ``b`` and/or cost ``q``."""
        if A is not None:
            self._vals = np.asarray(A, float)[self._perm]
        if b is not None:
            self.b = np.asarray(b, float)
        if q is not None:
            self.q = np.asarray(q, float)
            self._q_changed = True

    def _build(self, overrides):
        A = sp.csc_matrix((self._vals, self._indices, self._indptr), shape=self.shape)
        return clarabel.DefaultSolver(self._P, self.q, A, self.b, _cones(self.cones),
                                      _settings({**self._settings, **overrides}))

    def solve(self) -> Solution:
        """Solve with the current data, retrying on fresh solvers (:data:`TEMPLATE_RETRIES`)."""
        if self._solver is None:
            self._solver = self._build({})
        elif self._q_changed:
            self._solver.update(q=self.q, A=self._vals, b=self.b)
        else:
            self._solver.update(A=self._vals, b=self.b)
        self._q_changed = False
        sol = _attempts(self._solver.solve(), self._build, TEMPLATE_RETRIES, False)
        if sol.retried:
            self._solver = None
        return sol


Template = ClarabelTemplate  # the name the backend registry (rexfs.solvers) asks for
