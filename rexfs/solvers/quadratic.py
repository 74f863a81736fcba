"""A quadratic program described once, for every backend: ``min 1/2 x'Px + q'x  s.t.  A x = b,
G x <= h``; and what comes back. Only the adapter (:mod:`rexfs.solvers.qp`: qpsolvers' backends by
name, osqp's re-solved template) knows a backend's calls and status names; callers build a
:class:`QPProblem` and read a :class:`QPSolution` whose ``status`` is one of :mod:`rexfs.solvers.status`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["DEFAULT_QP", "QPProblem", "QPSolution"]

DEFAULT_QP = "osqp"  # the QP solver a caller gets unless it names one


@dataclass(frozen=True)
class QPProblem:
    """``min 1/2 x'Px + q'x  s.t.  A x = b, G x <= h``: ``P`` (n, n) positive semidefinite, sparse or
    dense; ``q`` and ``h`` default to zeros. Held as given, not copied."""

    P: Any
    A: Any
    b: Any
    G: Any
    q: Any = None
    h: Any = None


@dataclass
class QPSolution:
    """``status`` (optimal or numerical_failure: a QP backend proves no infeasibility here), ``x``
    (None unless optimal), the backend's own ``raw_status`` and its ``iterations`` (-1: not reported)."""

    status: str
    x: np.ndarray | None
    raw_status: str = ""
    iterations: int = -1
