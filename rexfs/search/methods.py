"""The search methods: a registry from a method's name to its search and what it can do.

:func:`rexfs.search.solve` looks a method up here and asks its capabilities, never its name. A new
method is one module with ``search(problem, *, tol, progress, criterion, **options) -> MethodOutcome``
(:class:`rexfs.search.result.MethodOutcome`, in the unit scaling of :mod:`rexfs.problem.scaling`) plus
one :class:`Method` entry below.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from . import dask_search
from . import exhaustive
from . import fast
from . import paper
from .arguments import check_top
from .result import MethodOutcome
from ..errors import InputError


@dataclass(frozen=True)
class Method:
    """One search method and its capabilities.

    * ``ranking``: ranks the ``top`` K best combinations (its search takes ``top``; ``top`` > 1 needs it).
    * ``certificates``: its result carries a certificate that ``rexfs verify`` checks (its outcome's
      ``engine`` is what :func:`rexfs.search.certificate.build_certificate` reads).
    * ``parallel``: spreads over worker processes (its search takes ``jobs``; other methods run in one).
    * ``distributed``: the same search split across a Dask cluster's workers (takes ``client``; None: none).
    * ``upper_bound``: its value is an upper bound of its contacts' true rho, not the optimum (the
      result says ``rho_is_upper_bound`` and gives ``rho_socp``, their exact Subproblem 1 value).
    """

    name: str
    search: Callable[..., MethodOutcome]
    ranking: bool = False
    certificates: bool = False
    parallel: bool = False
    upper_bound: bool = False
    distributed: Callable[..., MethodOutcome] | None = None


METHODS: dict[str, Method] = {m.name: m for m in (
    Method("paper", paper.search),  # steps 1-7 of REFS section III-C as published
    Method("exhaustive", exhaustive.search),  # every combination, every vertex: the test reference
    Method("modified", paper.search_modified, upper_bound=True),  # section IV-C: LPs only, sub-optimal
    Method("paper_sp2", paper.search_sp2_elimination),  # Subproblem 2 eliminates (Fig. 15)
    Method("fast", fast.search, ranking=True, certificates=True, parallel=True,
           distributed=dask_search.search),  # dual support bounds
)}
AUTO = "fast"  # the method of ``auto``: the best available


def choices() -> dict[str, Method]:
    """Every name :func:`rexfs.search.solve` takes: ``auto`` (:data:`AUTO`'s entry), then the methods."""
    return {"auto": METHODS[AUTO], **METHODS}


def method_names() -> tuple[str, ...]:
    return tuple(choices())


def check_method_top(method: str, top: int, *, field: str = "top") -> None:
    """``top`` > 1 needs a ranking method: :class:`~rexfs.errors.InputError` on ``field`` naming those that rank."""
    check_top(choices(), method, top, field=field)


def check_method_optimal(method: str, *, field: str, why: str) -> None:
    """``method`` must find the optimum (not an ``upper_bound`` method), because ``why``:
    :class:`~rexfs.errors.InputError` on ``field`` naming the methods that do."""
    m = choices().get(method)
    if m is not None and m.upper_bound:
        ok = ", ".join(k for k, v in choices().items() if not v.upper_bound)
        raise InputError(f"{method!r} returns an upper bound, not the optimum; {why} needs one of {ok}", field=field)
