"""Clarabel adapter: conic programs with a fixed sparsity pattern, re-solved with new data.

Clarabel solves ``min q'x  s.t.  A x + s = b, s in K``; its dual is ``max -b'z s.t. A'z + q = 0,
z in K*``. :class:`ConicTemplate` builds the solver once (presolve off, explicit zeros kept, so
``solver.update`` may change the values of ``A`` and ``b``) and re-solves it for each new right-hand
side or new set of coefficients -- the setup is paid once per structure, not once per solve.

Statuses: ``Solved`` -> optimal; ``PrimalInfeasible`` -> infeasible; anything else is retried with a
freshly built solver, then with stricter settings, and only then reported as ``numerical_failure``.
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from .status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL


def default_settings(**overrides) -> "clarabel.DefaultSettings":
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.presolve_enable = False  # required for data updates
    s.input_sparse_dropzeros = False
    for key, value in overrides.items():
        setattr(s, key, value)
    return s


_RETRY = {"max_iter": 400, "static_regularization_constant": 1e-7, "tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9}


@dataclass
class ConicSolution:
    status: str
    value: float
    x: np.ndarray
    z: np.ndarray
    raw_status: str
    iterations: int
    retried: bool = False


def _translate(raw: str) -> str | None:
    if raw == "Solved":
        return OPTIMAL
    if raw == "PrimalInfeasible":
        return INFEASIBLE
    return None


class ConicTemplate:
    """A clarabel conic program whose ``A`` values (same pattern) and ``b`` change between solves.

    ``rows, cols, vals`` give ``A``'s entries in any order (explicit zeros allowed); ``perm`` maps
    that order to clarabel's CSC order, so ``solve(A_values=...)`` takes values in *entry* order.
    """

    def __init__(self, q, rows, cols, vals, shape, b, cones, settings=None):
        self.q = np.asarray(q, float)
        self.cones = cones
        self.shape = shape
        rows = np.asarray(rows)
        cols = np.asarray(cols)
        order = np.lexsort((rows, cols))  # CSC: column-major, rows ascending
        self._perm = order
        if len(np.unique(cols[order] * shape[0] + rows[order])) != len(order):
            raise ValueError("duplicate entries in conic template")
        self._indices = rows[order].astype(np.int64)
        counts = np.bincount(cols, minlength=shape[1])
        self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.settings = settings or default_settings()
        self._vals = np.asarray(vals, float)[order]
        self.b = np.asarray(b, float).copy()
        self._P = sp.csc_matrix((shape[1], shape[1]))
        self._solver = None

    def __getstate__(self):  # clarabel objects do not pickle; rebuilt on the next solve
        state = self.__dict__.copy()
        state["_solver"] = None
        state["settings"] = None
        state["cones"] = [(type(c).__name__, c.dim) for c in self.cones]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.settings = default_settings()
        self.cones = [getattr(clarabel, name)(dim) for name, dim in self.cones]

    def _matrix(self, data):
        return sp.csc_matrix((data, self._indices, self._indptr), shape=self.shape)

    def _build(self, settings):
        return clarabel.DefaultSolver(self._P, self.q, self._matrix(self._vals), self.b, self.cones, settings)

    def solve(self, A_values=None, b=None) -> ConicSolution:
        """Solve with new entry values (in entry order) and/or a new right-hand side."""
        if A_values is not None:
            self._vals = np.asarray(A_values, float)[self._perm]
        if b is not None:
            self.b = np.asarray(b, float)
        if self._solver is None:
            self._solver = self._build(self.settings)
        else:
            self._solver.update(A=self._vals, b=self.b)
        sol = self._solver.solve()
        raw = str(sol.status)
        status = _translate(raw)
        retried = False
        if status is None:
            # a freshly built solver (an updated one can inherit a bad scaling), then stricter
            # settings; the persistent solver is rebuilt on the next call
            retried = True
            self._solver = None
            for settings in (self.settings, default_settings(**_RETRY)):
                sol = self._build(settings).solve()
                raw = str(sol.status)
                status = _translate(raw)
                if status is not None:
                    break
            status = status or NUMERICAL_FAILURE
        x = np.asarray(sol.x)
        value = float(sol.obj_val) if status == OPTIMAL else (np.inf if status == INFEASIBLE else np.nan)
        return ConicSolution(status, value, x, np.asarray(sol.z), raw, int(sol.iterations), retried)
