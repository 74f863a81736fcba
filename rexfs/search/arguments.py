"""The argument checks of the search API (:func:`rexfs.search.solve`, :func:`rexfs.search.common.evaluate`):
a wrong *type* raises ``TypeError``, a wrong *value* :class:`~rexfs.errors.InputError` naming the argument
(see :mod:`rexfs.validate`). Here, not in :mod:`rexfs.validate`, because they know the problem type,
which is built from the modules :mod:`rexfs.validate` checks (no import circle).
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping

import numpy as np

from ..errors import InputError
from ..problem.grasp_problem import GraspProblem
from ..validate import check_int

# The relative tolerances a search accepts: below TOL_MIN the solvers' own accuracy (~1e-8) cannot
# certify the claim; above TOL_MAX "optimal" would stop meaning the optimum.
TOL_MIN, TOL_MAX = 1e-7, 1e-2


def check_problem(problem) -> None:
    """``problem`` is a :class:`~rexfs.problem.grasp_problem.GraspProblem` (TypeError otherwise)."""
    if not isinstance(problem, GraspProblem):
        raise TypeError(f"problem must be a GraspProblem, got {type(problem).__name__}")


def check_search_args(problem, method, tol, top, criterion, jobs, methods: Mapping, dask=None) -> None:
    """The arguments of :func:`rexfs.search.solve` (first line of it); ``methods``: every method name it
    takes, to its :class:`~rexfs.search.methods.Method` (:func:`rexfs.search.methods.choices`)."""
    check_problem(problem)
    if not isinstance(method, str):
        raise TypeError(f"method must be a string, got {type(method).__name__} {method!r}")
    if method not in methods:
        raise InputError(f"unknown search method {method!r}; choose one of {', '.join(methods)}", field="method")
    if isinstance(tol, bool) or not isinstance(tol, numbers.Real):
        raise TypeError(f"tol must be a number, got {type(tol).__name__} {tol!r}")
    if not TOL_MIN <= tol <= TOL_MAX:
        raise InputError(f"must lie in [{TOL_MIN:g}, {TOL_MAX:g}] (relative), got {tol!r}", field="tol")
    check_top(methods, method, check_int(top, "top", minimum=1))
    if not isinstance(criterion, str):
        raise TypeError(f"criterion must be a string, got {type(criterion).__name__} {criterion!r}")
    if criterion not in ("max", "total"):
        raise InputError(f"unknown criterion {criterion!r} (max, total)", field="criterion")
    check_int(jobs, "jobs", minimum=1)
    if dask is not None and methods[method].distributed is None:
        split = ", ".join(name for name, m in methods.items() if m.distributed)
        raise InputError(f"method {method!r} cannot split one search across a Dask cluster ({split} can)",
                         field="method")


def check_top(methods: Mapping, method: str, top: int, *, field: str = "top") -> None:
    """``top`` > 1 needs a method of ``methods`` that ranks (its ``ranking`` capability)."""
    if top > 1 and not methods[method].ranking:
        rank = ", ".join(name for name, m in methods.items() if m.ranking)
        raise InputError(f"top = {top} needs a ranking method ({rank}), not {method!r}", field=field)


def check_contacts(problem, contacts) -> None:
    """``contacts`` of :func:`rexfs.search.common.evaluate`: ``problem.fingers`` distinct integer
    candidate indices (first line of it)."""
    check_problem(problem)
    if isinstance(contacts, (str, bytes)) or not hasattr(contacts, "__len__"):  # a generator would be spent
        raise TypeError(f"contacts must be a sequence of candidate indices, got {type(contacts).__name__} "
                        f"{contacts!r}")
    items = list(np.asarray(contacts).ravel()) if isinstance(contacts, np.ndarray) else list(contacts)
    for c in items:
        if isinstance(c, (bool, np.bool_)) or not isinstance(c, numbers.Integral):
            raise TypeError(f"contacts must be integer candidate indices, got {type(c).__name__} {c!r}")
    n = problem.candidates.n
    if len(items) != problem.fingers:
        raise InputError(f"expected {problem.fingers} contacts (the problem's fingers), got {len(items)}",
                         field="contacts")
    if len(set(int(c) for c in items)) != len(items) or any(not 0 <= c < n for c in items):
        raise InputError(f"must be distinct indices in [0, {n}), got {[int(c) for c in items]}", field="contacts")
