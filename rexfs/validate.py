"""Argument checks of the Python API and the bounds every input must respect.

The CLI and the API refuse the same things: a wrong *type* raises ``TypeError``, a wrong *value*
:class:`~rexfs.errors.InputError`; both name the argument (or the file and the dotted field), and
both fire before any work starts, never as an IndexError from deep inside a search. The checks
that know the problem type (``solve``'s and ``evaluate``'s arguments) are in
:mod:`rexfs.search.arguments`: this module sits below the problem's modules, which use it.

Bounds
------
* :data:`MAX_ABS` -- every number of a config, a candidate file or an array handed to the API has
  ``|x| <= 1e15``: products and squares of larger values overflow the solvers' doubles (a W_R
  vertex of -1e300 becomes ``inf`` in ``result.json``). Inputs of other scales are fine: the
  searches are scale-invariant.
* :data:`MAX_CONE_EDGES` -- the sides L of a polyhedral friction cone (``grasp.cone_edges``,
  ``closure.cone_edges``): at most 1024 (the paper uses 16; every side is one LP column per
  contact and W_R vertex, so a huge L only buys memory).
* :data:`MAX_CANDIDATES` -- a sampling may ask for at most 1,000,000 candidates (``count``, or what
  ``spacing``, ``cells`` and ``cap_pitch`` imply), refused before anything is allocated: the
  per-candidate arrays of a search take about a kilobyte each, and combinations grow as n^m.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import InputError

MAX_ABS = 1e15
MAX_CONE_EDGES = 1024
MIN_CONE_EDGES = 3
MAX_CANDIDATES = 1_000_000


def check_candidate_count(count: float, *, source: str | None, field: str, what: str = "") -> None:
    """A sampling that would produce ``count`` candidates is refused up front above :data:`MAX_CANDIDATES`."""
    if count > MAX_CANDIDATES:
        raise InputError(f"{what}asks for about {count:.3g} candidates, more than the {MAX_CANDIDATES:,} a run "
                         "accepts (each takes ~1 kB of search arrays)", source=source, field=field)


def document_number_problems(doc, source: str | None, prefix: str = "") -> list[InputError]:
    """Every number in a parsed TOML / JSON document that is not finite or of magnitude above
    :data:`MAX_ABS`: an InputError each, naming ``source`` and the dotted field (``task.vertices[0][2]``)."""
    if isinstance(doc, dict):
        return [e for k, v in doc.items() for e in document_number_problems(v, source, f"{prefix}.{k}" if prefix
                                                                            else str(k))]
    if isinstance(doc, (list, tuple)):
        return [e for i, v in enumerate(doc) for e in document_number_problems(v, source, f"{prefix}[{i}]")]
    if isinstance(doc, numbers.Real) and not isinstance(doc, bool):
        try:
            check_number(doc, source=source, field=prefix or None)
        except InputError as e:
            return [e]
    return []


def check_number(value, *, source: str | None = None, field: str | None = None) -> None:
    """One finite number of magnitude <= :data:`MAX_ABS` (InputError otherwise)."""
    if not math.isfinite(value):
        raise InputError(f"must be finite, got {value!r}", source=source, field=field)
    if abs(value) > MAX_ABS:
        raise InputError(f"magnitude {float(value):.3g} exceeds the limit {MAX_ABS:g} (rescale the units)",
                         source=source, field=field)


def check_array(arr: np.ndarray, *, source: str | None = None, field: str | None = None) -> None:
    """Every entry finite and of magnitude <= :data:`MAX_ABS`; the first bad one is named by row."""
    a = np.asarray(arr, dtype=float)
    bad = ~np.isfinite(a) | (np.abs(np.nan_to_num(a, nan=0.0, posinf=np.inf)) > MAX_ABS)
    if bad.any():
        where = np.argwhere(bad)[0]
        value = a[tuple(where)]
        row = f" in row {int(where[0])}" if a.ndim >= 1 else ""
        what = "non-finite value" if not np.isfinite(value) else f"magnitude {value:.3g} above the limit {MAX_ABS:g}"
        raise InputError(f"{what}{row}", source=source, field=field)


def check_cone_edges(value: int, *, source: str | None = None, field: str = "grasp.cone_edges") -> None:
    if not MIN_CONE_EDGES <= value <= MAX_CONE_EDGES:
        raise InputError(f"must be between {MIN_CONE_EDGES} and {MAX_CONE_EDGES}, got {value!r} (the sides of each "
                         "polyhedral friction cone; the paper uses 16, and each side costs one LP column per "
                         "contact and W_R vertex)", source=source, field=field)


def check_int(value, name: str, *, minimum: int | None = None) -> int:
    """An ``int`` (numpy integers too, never bool or float) ``>= minimum``; TypeError / InputError."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    if minimum is not None and value < minimum:
        raise InputError(f"must be >= {minimum}, got {value!r}", field=name)
    return int(value)
