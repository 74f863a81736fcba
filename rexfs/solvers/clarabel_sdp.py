"""Clarabel adapter for conic programs with zero, nonnegative, second-order and PSD cones.

Clarabel solves ``min q'x (+ x'Px/2)  s.t.  A x + s = b, s in K``; its dual is
``max -b'z  s.t.  A'z + q = 0, z in K*``. Cones are described by plain tuples, in row order:
``("zero", d)``, ``("nonneg", d)``, ``("soc", d)`` (``s[0] >= ||s[1:]||``) and ``("psd", n)``
(an ``n x n`` PSD matrix stored in ``n(n+1)/2`` rows, see :func:`svec`).

PSD vectorization (clarabel's ``PSDTriangleConeT(n)``): the upper triangle, column by column,
``(0,0), (0,1), (1,1), (0,2), (1,2), (2,2), ...``, off-diagonal entries multiplied by ``sqrt(2)``
so that ``svec(A)'svec(B) = trace(A B)``.

Statuses: ``Solved`` -> optimal; ``PrimalInfeasible`` -> infeasible (the dual ray ``z`` is kept: it
is the Farkas certificate ``A'z = 0, b'z < 0, z in K*``); anything else is retried with fresh
solvers (:data:`RETRIES`: equilibration off, then ``max_iter = 500``), then reported as
``numerical_failure``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import clarabel
import numpy as np
import scipy.sparse as sp

from .status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL

__all__ = ["SDPSolution", "solve_conic", "svec", "smat", "psd_triangle_index", "svec_dim", "cone_dim", "project_dual",
           "infeasibility_proof"]

_SQRT2 = np.sqrt(2.0)
# measured on the reachability map: most NumericalError / InsufficientProgress stops of the IK
# relaxations near the workspace boundary end PrimalInfeasible once equilibration is off
RETRIES = ({"equilibrate_enable": False, "max_iter": 500}, {"max_iter": 500})
_CONE_TYPES = {"zero": "ZeroConeT", "nonneg": "NonnegativeConeT", "soc": "SecondOrderConeT",
               "psd": "PSDTriangleConeT"}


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
    """Scaled column-major upper triangle of the symmetric matrix ``M`` (clarabel's PSD vector)."""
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


def cone_dim(cone) -> int:
    """Rows taken by one cone tuple."""
    kind, d = cone
    return svec_dim(d) if kind == "psd" else int(d)


def _clarabel_cones(cones):
    out = []
    for kind, d in cones:
        if kind not in _CONE_TYPES:
            raise ValueError(f"unknown cone kind {kind!r}")
        out.append(getattr(clarabel, _CONE_TYPES[kind])(int(d)))
    return out


def _settings(**overrides):
    s = clarabel.DefaultSettings()
    s.verbose = False
    for key, value in overrides.items():
        setattr(s, key, value)
    return s


@dataclass
class SDPSolution:
    """What came back: primal ``x``, slack ``s``, dual ``z`` (the certificate when infeasible)."""

    status: str
    value: float
    x: np.ndarray
    s: np.ndarray
    z: np.ndarray
    raw_status: str
    iterations: int
    retried: bool = False


def _translate(raw: str):
    if raw == "Solved":
        return OPTIMAL
    if raw == "PrimalInfeasible":
        return INFEASIBLE
    return None


def solve_conic(q, A, b, cones, *, P=None, settings: dict | None = None,
                keep_almost: bool = False) -> SDPSolution:
    """Solve ``min q'x s.t. A x + s = b, s in cones`` with clarabel.

    ``A`` is any scipy sparse matrix (or dense array) whose rows follow ``cones`` in order;
    ``settings`` are clarabel ``DefaultSettings`` overrides. An unsolved status is retried once on
    a fresh solver with more iterations, except ``AlmostSolved`` when ``keep_almost`` (the caller
    uses such iterates as proposals only; status stays ``numerical_failure``, ``raw_status`` tells).
    """
    q = np.asarray(q, float)
    b = np.asarray(b, float)
    A = sp.csc_matrix(A, dtype=float)
    m = sum(cone_dim(c) for c in cones)
    if A.shape != (m, q.size) or b.size != m:
        raise ValueError(f"A is {A.shape}, b has {b.size} rows, cones need {m} rows and q has {q.size}")
    P = sp.csc_matrix((q.size, q.size)) if P is None else sp.triu(sp.csc_matrix(P, dtype=float)).tocsc()
    K = _clarabel_cones(cones)
    base = dict(settings or {})
    sol = clarabel.DefaultSolver(P, q, A, b, K, _settings(**base)).solve()
    raw = str(sol.status)
    status = _translate(raw)
    retried = False
    for retry in RETRIES:  # fresh solvers: without equilibration, then with more iterations
        if status is not None or (keep_almost and raw == "AlmostSolved"):
            break
        retried = True
        sol = clarabel.DefaultSolver(P, q, A, b, K, _settings(**{**base, **retry})).solve()
        raw = str(sol.status)
        status = _translate(raw)
    status = status or NUMERICAL_FAILURE
    value = float(sol.obj_val) if status == OPTIMAL else (np.inf if status == INFEASIBLE else np.nan)
    return SDPSolution(status, value, np.asarray(sol.x), np.asarray(sol.s), np.asarray(sol.z), raw,
                       int(sol.iterations), retried)


def project_dual(y, cones) -> np.ndarray:
    """Euclidean projection of ``y`` onto the dual cone ``K*`` (zero -> free, nonneg, SOC and PSD
    are self-dual; PSD in the scaled vectorization, where the projection clips eigenvalues)."""
    y = np.asarray(y, float).copy()
    k = 0
    for kind, d in cones:
        n = cone_dim((kind, d))
        seg = y[k:k + n]
        if kind == "nonneg":
            y[k:k + n] = np.maximum(seg, 0.0)
        elif kind == "soc":
            t, v = seg[0], seg[1:]
            nv = np.linalg.norm(v)
            if nv > t:
                y[k:k + n] = 0.0 if nv <= -t else np.concatenate([[(t + nv) / 2], (t + nv) / (2 * nv) * v])
        elif kind == "psd":
            w, U = np.linalg.eigh(smat(seg))
            y[k:k + n] = svec((U * np.maximum(w, 0.0)) @ U.T)
        k += n
    return y


def infeasibility_proof(A, b, cones, y, x_bound: float) -> float | None:
    """Check a Farkas ray ``y`` of ``A x + s = b, s in K`` ourselves: after projecting ``y`` onto
    ``K*``, any feasible ``x`` with ``|x|_inf <= x_bound`` gives ``b'y = y'A x + y's >= -|A'y|_1 x_bound``;
    so ``b'y < -|A'y|_1 x_bound`` proves that no such ``x`` exists. Returns the margin
    ``-b'y - |A'y|_1 x_bound`` (normalized by ``|y|_1``) when positive, else ``None``. This turns a
    ray that clarabel could only certify to reduced accuracy (``AlmostPrimalInfeasible``) into a
    proof when the margin is clear, with ``x_bound`` a bound the caller knows for its variables."""
    yp = project_dual(y, cones)
    scale = float(np.abs(yp).sum())
    if not np.isfinite(scale) or scale == 0.0:
        return None
    yp = yp / scale
    r = np.abs(sp.csc_matrix(A).T @ yp).sum()
    margin = -(np.asarray(b, float) @ yp) - r * float(x_bound)
    return float(margin) if margin > 1e-9 else None
