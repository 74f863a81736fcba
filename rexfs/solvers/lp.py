"""A linear program described once, for every backend: ``min c'x  s.t.  A_ub x <= b_ub, A_eq x = b_eq,
lo <= x <= hi``; and what comes back. Only the adapters (:mod:`rexfs.solvers.highs_lp`) know a
backend's calls and status names; callers build an :class:`LPProblem` and read an :class:`LPSolution`
whose ``status`` is one of :mod:`rexfs.solvers.status`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["LPProblem", "LPSolution"]


@dataclass(frozen=True)
class LPProblem:
    """``min c'x  s.t.  A_ub x <= b_ub, A_eq x = b_eq, bounds``. ``A_ub`` / ``b_ub`` and ``A_eq`` /
    ``b_eq`` may each be None (no such rows); ``bounds``: one ``(lo, hi)`` for every variable, or one
    pair for all (None: unbounded that side); default ``(0, None)``, x >= 0, scipy's convention.
    The arrays are held as given, not copied: the search builds one per vertex of W_R."""

    c: Any
    A_ub: Any = None
    b_ub: Any = None
    A_eq: Any = None
    b_eq: Any = None
    bounds: Any = (0, None)


@dataclass
class LPSolution:
    """``status`` (optimal, infeasible or numerical_failure), ``value`` the objective (``inf`` when
    infeasible, ``nan`` when not solved), ``x`` (None unless optimal) and the backend's ``message``."""

    status: str
    value: float
    x: np.ndarray | None
    message: str
