"""A tiny program builder for bilinear matrix inequalities (BMIs), and its SDP lifting.

Decision variables ``x`` are created with :meth:`Program.new_vars`; expressions are polynomials of
degree <= 2 in ``x`` (:class:`Expr`). Constraints: equalities, inequalities ``expr >= 0``, second-order
cones ``||(e1, e2, ...)|| <= t`` and symmetric matrix inequalities ``M(x) >= 0`` (an LMI when ``M`` is
affine, a BMI, eq. (2) of Dai-Majumdar-Tedrake, when it has products ``x_i x_j``).

Lifting (eq. 3-7): each product ``x_i x_j`` that occurs becomes the lifted variable ``X_ij``. The
variables that occur in products form a graph (an edge per product); each connected component ``I``
gets one PSD block ``[[X_II, x_I], [x_I', 1]] >= 0`` (eq. 7), whose entries are *all* created (those
no constraint uses are free variables of the block). Dropping ``rank = 1`` leaves a convex SDP whose
infeasibility proves the original program infeasible.
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Real

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..solvers.conic import Nonnegative, PSDTriangle, SecondOrder, Zero, psd_triangle_index

__all__ = ["Expr", "Inequality", "Program", "LiftedProgram"]


class Expr:
    """``const + sum lin[i] x_i + sum quad[(i, j)] x_i x_j`` (keys ``i <= j``)."""

    __slots__ = ("const", "lin", "quad")
    __array_priority__ = 1000

    def __init__(self, const=0.0, lin=None, quad=None):
        self.const = float(const)
        self.lin = dict(lin or {})
        self.quad = dict(quad or {})

    @staticmethod
    def var(i: int) -> "Expr":
        return Expr(0.0, {int(i): 1.0})

    @property
    def degree(self) -> int:
        if any(v != 0 for v in self.quad.values()):
            return 2
        return 1 if any(v != 0 for v in self.lin.values()) else 0

    def variables(self) -> set:
        return set(self.lin) | {i for key in self.quad for i in key}

    def value(self, x) -> float:
        v = self.const + sum(c * x[i] for i, c in self.lin.items())
        return float(v + sum(c * x[i] * x[j] for (i, j), c in self.quad.items()))

    def __repr__(self):
        return f"Expr(const={self.const}, lin={self.lin}, quad={self.quad})"

    # arithmetic ------------------------------------------------------------------------------
    def __add__(self, other):
        other = as_expr(other)
        lin = dict(self.lin)
        for i, c in other.lin.items():
            lin[i] = lin.get(i, 0.0) + c
        quad = dict(self.quad)
        for k, c in other.quad.items():
            quad[k] = quad.get(k, 0.0) + c
        return Expr(self.const + other.const, lin, quad)

    __radd__ = __add__

    def __neg__(self):
        return Expr(-self.const, {i: -c for i, c in self.lin.items()}, {k: -c for k, c in self.quad.items()})

    def __pos__(self):
        return self

    def __sub__(self, other):
        return self + (-as_expr(other))

    def __rsub__(self, other):
        return as_expr(other) + (-self)

    def __mul__(self, other):
        if isinstance(other, (Real, np.number)):
            s = float(other)
            return Expr(s * self.const, {i: s * c for i, c in self.lin.items()},
                        {k: s * c for k, c in self.quad.items()})
        other = as_expr(other)
        if self.degree + other.degree > 2:
            raise InputError("product of expressions has degree > 2")
        # (a0 + a'x + Qa)(b0 + b'x + Qb) = a0 (b0 + b'x + Qb) + b0 (a'x + Qa) + (a'x)(b'x)
        out = other * self.const + Expr(0.0, self.lin, self.quad) * other.const
        quad = dict(out.quad)
        for i, a in self.lin.items():
            for j, b in other.lin.items():
                key = (i, j) if i <= j else (j, i)
                quad[key] = quad.get(key, 0.0) + a * b
        return Expr(out.const, out.lin, quad)

    __rmul__ = __mul__

    def __truediv__(self, other):
        if not isinstance(other, (Real, np.number)):
            raise InputError("can only divide an expression by a number")
        return self * (1.0 / float(other))

    def __ge__(self, other):
        return Inequality(self - other)

    def __le__(self, other):
        return Inequality(as_expr(other) - self)


def as_expr(v) -> Expr:
    if isinstance(v, Expr):
        return v
    if isinstance(v, (Real, np.number)):
        if not np.isfinite(float(v)):
            raise InputError(f"non-finite constant {v!r} in an expression")
        return Expr(float(v))
    raise InputError(f"cannot use {type(v).__name__} as an expression")


@dataclass(frozen=True)
class Inequality:
    """``expr >= 0`` (what ``a >= b`` on expressions builds)."""

    expr: Expr


def _flat(items):
    arr = np.asarray(items, dtype=object).ravel()
    return [a.expr if isinstance(a, Inequality) else as_expr(a) for a in arr]


class Program:
    """Variables, degree-<=2 constraints and an affine objective; lifted once by :meth:`lift`."""

    def __init__(self):
        self.n = 0
        self.names: list[str] = []
        self.equalities: list[Expr] = []
        self.inequalities: list[Expr] = []
        self.socs: list[list[Expr]] = []
        self.lmis: list[list[list[Expr]]] = []
        self.objective = Expr()

    def new_vars(self, n: int, name: str = "x") -> np.ndarray:
        """``n`` new variables as an object array of :class:`Expr` (works with numpy arithmetic)."""
        if int(n) != n or n < 0:
            raise InputError(f"number of variables must be a non-negative integer, got {n!r}")
        start = self.n
        self.n += int(n)
        self.names += [f"{name}[{k}]" for k in range(int(n))]
        out = np.empty(int(n), dtype=object)
        for k in range(int(n)):
            out[k] = Expr.var(start + k)
        return out

    def _check(self, exprs):
        for e in exprs:
            if any(i >= self.n for i in e.variables()):
                raise InputError("expression uses a variable of another program")
        return exprs

    def add_eq(self, expr) -> None:
        """``expr == 0`` (a scalar or an array of expressions, elementwise)."""
        self.equalities += self._check(_flat(expr))

    def add_ineq(self, ineq) -> None:
        """``expr >= 0``: pass ``a >= b``, an :class:`Inequality`, an expression, or an array of them."""
        self.inequalities += self._check(_flat(ineq))

    def add_soc(self, entries) -> None:
        """``||(e1, e2, ...)||_2 <= t`` for ``entries = [t, e1, e2, ...]`` (degree <= 2 entries, lifted)."""
        exprs = self._check(_flat(entries))
        if len(exprs) < 2:
            raise InputError("a second-order cone needs [t, e1, ...] with at least one e")
        self.socs.append(exprs)

    def add_lmi(self, matrix) -> None:
        """``M >= 0`` (PSD) for a symmetric square matrix of degree-<=2 expressions."""
        M = np.asarray(matrix, dtype=object)
        if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
            raise InputError(f"an LMI needs a non-empty square matrix, got shape {M.shape}")
        k = M.shape[0]
        rows = [self._check([as_expr(M[r, c]) for c in range(k)]) for r in range(k)]
        for r in range(k):
            for c in range(r + 1, k):
                d = rows[r][c] - rows[c][r]
                if abs(d.const) > 1e-12 or any(abs(v) > 1e-12 for v in (*d.lin.values(), *d.quad.values())):
                    raise InputError(f"LMI matrix is not symmetric at ({r}, {c})")
        self.lmis.append(rows)

    def minimize(self, expr) -> None:
        e = self._check([as_expr(expr)])[0]
        if e.degree > 1:
            raise InputError("the objective must be affine")
        self.objective = e

    # exact residuals of the original (un-lifted) constraints ---------------------------------
    def violations(self, x) -> dict:
        """Largest violation of each kind of original constraint at ``x`` (0 when satisfied)."""
        x = np.asarray(x, float)
        if x.shape != (self.n,):
            raise InputError(f"x must have shape ({self.n},), got {x.shape}")
        eq = max((abs(e.value(x)) for e in self.equalities), default=0.0)
        ineq = max((max(0.0, -e.value(x)) for e in self.inequalities), default=0.0)
        soc = 0.0
        for t, *es in self.socs:
            soc = max(soc, np.linalg.norm([e.value(x) for e in es]) - t.value(x))
        lmi = 0.0
        for rows in self.lmis:
            M = np.array([[e.value(x) for e in row] for row in rows])
            lmi = max(lmi, -np.linalg.eigvalsh((M + M.T) / 2)[0])
        return {"eq": eq, "ineq": ineq, "soc": max(soc, 0.0), "lmi": max(lmi, 0.0)}

    def evaluate(self, x) -> float:
        """Max violation of the original bilinear constraints at ``x`` (exact products, no lifting)."""
        return float(max(self.violations(x).values()))

    # lifting -------------------------------------------------------------------------------
    def lift(self) -> "LiftedProgram":
        return LiftedProgram.build(self)


def _components(n, edges, nodes):
    parent = list(range(n))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i, j in edges:
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    groups: dict[int, list[int]] = {}
    for v in sorted(nodes):
        groups.setdefault(find(v), []).append(v)
    return [np.array(g, dtype=np.int64) for g in groups.values()]


@dataclass
class LiftedProgram:
    """The SDP relaxation ``min q'z s.t. A z + s = b, s in cones`` over ``z = (x, lifted block entries)``.

    ``blocks[k]`` lists the original variables ``I_k``; ``block_X[k][a, b]`` is the index in ``z`` of
    ``X_{I_k[a], I_k[b]}``. ``trace_cost`` is the sum of the block traces (Algorithm 1's first step);
    ``objective`` the lifted objective.
    """

    n_x: int
    n_z: int
    A: sp.csc_matrix
    b: np.ndarray
    cones: list  # neutral cones of rexfs.solvers.conic, in row order
    blocks: list
    block_X: list
    trace_cost: np.ndarray
    objective: np.ndarray
    objective_const: float

    @classmethod
    def build(cls, prog: Program) -> "LiftedProgram":
        all_exprs = [*prog.equalities, *prog.inequalities, *(e for s in prog.socs for e in s),
                     *(e for rows in prog.lmis for row in rows for e in row)]
        edges, nodes = set(), set()
        for e in all_exprs:
            for (i, j), c in e.quad.items():
                if c != 0:
                    nodes.update((i, j))
                    edges.add((i, j))
        blocks = _components(prog.n, edges, nodes)
        nz = prog.n
        block_X, lifted = [], {}
        for I in blocks:
            k = len(I)
            idx = np.zeros((k, k), dtype=np.int64)
            for bcol in range(k):
                for a in range(bcol + 1):
                    idx[a, bcol] = idx[bcol, a] = nz
                    lifted[(int(I[a]), int(I[bcol]))] = nz
                    nz += 1
            block_X.append(idx)

        def row(e: Expr):
            coef = {}
            for i, c in e.lin.items():
                coef[i] = coef.get(i, 0.0) + c
            for key, c in e.quad.items():
                if c != 0:
                    coef[lifted[key]] = coef.get(lifted[key], 0.0) + c
            return coef, e.const

        # each cone with its list of affine rows (coef dict, const, scale); s = scale * (coef'z + const)
        groups = [(Zero, [row(e) for e in prog.equalities]), (Nonnegative, [row(e) for e in prog.inequalities])]
        groups = [(cone(len(rows)), rows) for cone, rows in groups]
        groups += [(SecondOrder(len(s)), [row(e) for e in s]) for s in prog.socs]
        for rows in prog.lmis:
            r, c, scale = psd_triangle_index(len(rows))
            groups.append((PSDTriangle(len(rows)), [(*row(rows[a][bb]), sc) for a, bb, sc in zip(r, c, scale)]))
        for I, idx in zip(blocks, block_X):
            k = len(I)
            entries = [[({int(idx[a, bb]): 1.0}, 0.0) for bb in range(k)] + [({int(I[a]): 1.0}, 0.0)]
                       for a in range(k)]
            entries.append([({int(I[bb]): 1.0}, 0.0) for bb in range(k)] + [({}, 1.0)])
            r, c, scale = psd_triangle_index(k + 1)
            groups.append((PSDTriangle(k + 1), [(*entries[a][bb], sc) for a, bb, sc in zip(r, c, scale)]))

        ri, ci, vals, b, cones = [], [], [], [], []
        m = 0
        for cone, rows in groups:
            if not rows:
                continue
            assert cone.rows == len(rows)
            cones.append(cone)
            for entry in rows:
                coef, const = entry[0], entry[1]
                scale = entry[2] if len(entry) > 2 else 1.0
                for j, v in coef.items():
                    ri.append(m)
                    ci.append(j)
                    vals.append(-scale * v)  # A z + s = b with s = scale * (coef'z + const)
                b.append(scale * const)
                m += 1
        A = sp.csc_matrix((vals, (ri, ci)), shape=(m, nz))
        trace = np.zeros(nz)
        for idx in block_X:
            trace[np.diag(idx)] = 1.0
        obj = np.zeros(nz)
        for i, c in prog.objective.lin.items():
            obj[i] += c
        return cls(prog.n, nz, A, np.asarray(b, float), cones, blocks, block_X, trace, obj,
                   prog.objective.const)

    def x_of(self, z) -> np.ndarray:
        return np.asarray(z[: self.n_x], float)
