"""Combinatorial searches over contact combinations (REFS eq. 5).

The package's public names, re-exported: :func:`solve` and :func:`check_deadline` (the driver,
:mod:`.driver`), and the method registry :data:`METHODS`, :class:`Method`, :data:`AUTO` and
:func:`method_names` (:mod:`.methods`). The methods themselves: :mod:`.paper`, :mod:`.exhaustive`,
:mod:`.fast` (and :mod:`.dask_search`, the fast search across a Dask cluster).
"""

from __future__ import annotations

from .driver import check_deadline, solve
from .methods import AUTO, METHODS, Method, method_names

__all__ = ["AUTO", "METHODS", "Method", "check_deadline", "method_names", "solve"]
