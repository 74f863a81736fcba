"""A conic program described once, for every backend: ``min q'x + x'Px/2  s.t.  A x + s = b, s in K``.

``K`` is a product of the cones below, in row order; the dual is ``max -b'z  s.t.  A'z + q = 0
(P = 0), z in K*``. Callers build a :class:`ConicProblem` from these neutral cones and read a
:class:`Solution` whose ``status`` is one of :mod:`rexfs.solvers.status`; only the adapters
(:mod:`rexfs.solvers.clarabel_conic`) know a backend's cone types, settings and status names.

* :class:`Zero` ``(dim)``: ``s = 0`` (equalities);
* :class:`Nonnegative` ``(dim)``: ``s >= 0``;
* :class:`SecondOrder` ``(dim)``: ``s[0] >= ||s[1:]||``;
* :class:`PSDTriangle` ``(n)``: an ``n x n`` PSD matrix in ``n(n+1)/2`` rows (:func:`svec`).

PSD vectorization: the upper triangle, column by column, ``(0,0), (0,1), (1,1), (0,2), (1,2), (2,2),
...``, off-diagonal entries multiplied by ``sqrt(2)`` so that ``svec(A)'svec(B) = trace(A B)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.sparse as sp

from .status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL

__all__ = ["Zero", "Nonnegative", "SecondOrder", "PSDTriangle", "ConicProblem", "Solution", "svec", "smat",
           "psd_triangle_index", "svec_dim", "NAMED_CONES", "project_dual", "infeasibility_proof"]

_SQRT2 = np.sqrt(2.0)


@dataclass(frozen=True)
class _VectorCone:
    """A cone on ``dim`` consecutive rows of ``s``."""

    dim: int

    @property
    def rows(self) -> int:
        return int(self.dim)


@dataclass(frozen=True)
class Zero(_VectorCone):
    """``s = 0``."""


@dataclass(frozen=True)
class Nonnegative(_VectorCone):
    """``s >= 0``."""


@dataclass(frozen=True)
class SecondOrder(_VectorCone):
    """``s_0 >= ||s_1:||``."""


@dataclass(frozen=True)
class PSDTriangle:
    n: int

    @property
    def rows(self) -> int:
        return svec_dim(self.n)


# the cones by the names the contact models use for their rows (rexfs.problem.contacts.ConeRows)
NAMED_CONES = {"zero": Zero, "nonneg": Nonnegative, "soc": SecondOrder}


def svec_dim(n: int) -> int:
    """Number of rows of an ``n x n`` PSD cone."""
    return n * (n + 1) // 2


@lru_cache(maxsize=256)
def _index(n: int):
    rows = np.concatenate([np.arange(j + 1) for j in range(n)]).astype(np.int64) if n else np.zeros(0, np.int64)
    cols = np.concatenate([np.full(j + 1, j) for j in range(n)]).astype(np.int64) if n else np.zeros(0, np.int64)
    scale = np.where(rows == cols, 1.0, _SQRT2)
    for a in (rows, cols, scale):
        a.setflags(write=False)
    return rows, cols, scale


def psd_triangle_index(n: int):
    """``(rows, cols, scale)``: cone row ``k`` holds ``scale[k] * M[rows[k], cols[k]]`` (rows <= cols)."""
    return _index(int(n))


def svec(M) -> np.ndarray:
    """Scaled column-major upper triangle of the symmetric matrix ``M`` (the PSD cone's vector)."""
    M = np.asarray(M, float)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise ValueError(f"svec needs a square matrix, got shape {M.shape}")
    rows, cols, scale = psd_triangle_index(M.shape[0])
    return scale * M[rows, cols]


def smat(v) -> np.ndarray:
    """Inverse of :func:`svec`: the symmetric matrix whose cone vector is ``v``."""
    v = np.asarray(v, float)
    n = int(round((np.sqrt(8 * v.size + 1) - 1) / 2))
    if svec_dim(n) != v.size:
        raise ValueError(f"{v.size} is not a triangular number n(n+1)/2")
    rows, cols, scale = psd_triangle_index(n)
    M = np.zeros((n, n))
    M[rows, cols] = v / scale
    M[cols, rows] = v / scale
    return M


@dataclass(frozen=True)
class ConicProblem:
    """``min q'x + x'Px/2  s.t.  A x + s = b, s in cones``: ``A`` (any scipy sparse matrix or dense
    array) has one row per cone row, in order; ``P`` (default 0) only its upper triangle is read.
    Stored as float arrays and CSC matrices; shapes are checked here."""

    q: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    cones: tuple
    P: sp.csc_matrix | None = None

    def __post_init__(self):
        q = np.asarray(self.q, float)
        b = np.asarray(self.b, float)
        A = sp.csc_matrix(self.A, dtype=float)
        cones = tuple(self.cones)
        m = sum(c.rows for c in cones)
        if A.shape != (m, q.size) or b.size != m:
            raise ValueError(f"A is {A.shape}, b has {b.size} rows, cones need {m} rows and q has {q.size}")
        P = sp.csc_matrix((q.size, q.size)) if self.P is None else sp.triu(sp.csc_matrix(self.P, dtype=float)).tocsc()
        for name, value in (("q", q), ("A", A), ("b", b), ("cones", cones), ("P", P)):
            object.__setattr__(self, name, value)


class _Vector:
    """A float array read from the backend's answer on first use, then kept in the instance (like
    ``functools.cached_property``, without its lock: this is on the search's hot path)."""

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, solution, owner=None):
        if solution is None:
            return self
        v = solution.__dict__[self.name] = np.array(getattr(solution.answer, self.name), dtype=float)
        return v


@dataclass
class Solution:
    """What came back: primal ``x``, slack ``s``, dual ``z`` (the Farkas ray ``A'z = 0, b'z < 0,
    z in K*`` when infeasible); ``value`` the objective (``inf`` when infeasible, ``nan`` when not
    solved, the reduced-accuracy objective when inexact); ``iterations``; ``solve_time`` (s, the
    backend's own clock); ``raw_status`` the backend's own word (for messages only); ``retried``:
    the adapter needed more than one attempt.

    ``x``, ``s`` and ``z`` are float arrays read from ``answer`` (the backend's result, any object
    with the sequences ``x``, ``s``, ``z``) on first use: the search's hot path reads only two of them.
    """

    status: str
    value: float
    iterations: int
    solve_time: float
    raw_status: str
    retried: bool
    answer: Any = field(repr=False)
    x = _Vector()
    s = _Vector()
    z = _Vector()

    @property
    def exact_status(self) -> str:
        """``status`` for a caller with no use for reduced accuracy: anything but optimal or
        infeasible (an inexact answer included) is a ``numerical_failure``."""
        return self.status if self.status in (OPTIMAL, INFEASIBLE) else NUMERICAL_FAILURE


def project_dual(y, cones) -> np.ndarray:
    """Euclidean projection of ``y`` onto the dual cone ``K*`` (zero -> free, nonneg, SOC and PSD
    are self-dual; PSD in the scaled vectorization, where the projection clips eigenvalues)."""
    y = np.asarray(y, float).copy()
    k = 0
    for cone in cones:
        n = cone.rows
        seg = y[k:k + n]
        if isinstance(cone, Nonnegative):
            y[k:k + n] = np.maximum(seg, 0.0)
        elif isinstance(cone, SecondOrder):
            t, v = seg[0], seg[1:]
            nv = np.linalg.norm(v)
            if nv > t:
                y[k:k + n] = 0.0 if nv <= -t else np.concatenate([[(t + nv) / 2], (t + nv) / (2 * nv) * v])
        elif isinstance(cone, PSDTriangle):
            w, U = np.linalg.eigh(smat(seg))
            y[k:k + n] = svec((U * np.maximum(w, 0.0)) @ U.T)
        k += n
    return y


def infeasibility_proof(A, b, cones, y, x_bound: float) -> float | None:
    """Check a Farkas ray ``y`` of ``A x + s = b, s in K`` ourselves: after projecting ``y`` onto
    ``K*``, any feasible ``x`` with ``|x|_inf <= x_bound`` gives ``b'y = y'A x + y's >= -|A'y|_1 x_bound``;
    so ``b'y < -|A'y|_1 x_bound`` proves that no such ``x`` exists. Returns the margin
    ``-b'y - |A'y|_1 x_bound`` (normalized by ``|y|_1``) when positive, else ``None``. This turns a
    ray that the solver could only certify to reduced accuracy (status ``inexact_infeasible``) into a
    proof when the margin is clear, with ``x_bound`` a bound the caller knows for its variables."""
    yp = project_dual(y, cones)
    scale = float(np.abs(yp).sum())
    if not np.isfinite(scale) or scale == 0.0:
        return None
    yp = yp / scale
    r = np.abs(sp.csc_matrix(A).T @ yp).sum()
    margin = -(np.asarray(b, float) @ yp) - r * float(x_bound)
    return float(margin) if margin > 1e-9 else None
