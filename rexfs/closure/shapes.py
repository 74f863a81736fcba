"""The surfaces of force-closure synthesis (sec. 3.1 and eq. 15-17 of Dai-Majumdar-Tedrake).

Each shape adds one contact's surface constraints to a BMI :class:`~rexfs.bmi.Program`
(``add_contact(prog, x)`` returns the outward unit normal ``c`` as expressions) and, for the
independent check, measures points against the exact surface (``residual``, ``normals``). Not the
candidate-producing objects of :mod:`rexfs.geometry` (``Sphere``, ``Cylinder``, ...): these are
surfaces the contacts move on, hence their names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from ..bmi import Program
from ..errors import InputError

__all__ = ["SphereSurface", "CylinderSurface", "EllipsoidSurface", "PolyhedronSurface", "bipyramid", "SURFACE_TOL",
           "NORMAL_TOL"]

SURFACE_TOL = 1e-6
NORMAL_TOL = 1e-4  # max |c_solver - c_facet| (the plane constraints hold to feas_tol ~ 1e-6 only)


@dataclass(frozen=True)
class SphereSurface:
    radius: float = 1.0

    def add_contact(self, prog: Program, x):
        prog.add_eq(x @ x - self.radius ** 2)
        return x / self.radius

    def residual(self, p):
        return np.abs(np.linalg.norm(p, axis=1) - self.radius)

    def normals(self, p):
        return p / np.linalg.norm(p, axis=1, keepdims=True)


@dataclass(frozen=True)
class CylinderSurface:
    """Side surface of ``x^2 + y^2 = r^2``, ``|z| <= height / 2`` (axis along z)."""

    radius: float = 1.0
    height: float = 2.0

    def add_contact(self, prog: Program, x):
        prog.add_eq(x[0] * x[0] + x[1] * x[1] - self.radius ** 2)
        prog.add_ineq(self.height / 2 - x[2] >= 0)
        prog.add_ineq(x[2] + self.height / 2 >= 0)
        return np.array([x[0] / self.radius, x[1] / self.radius, 0.0 * x[0]], dtype=object)

    def residual(self, p):
        radial = np.abs(np.hypot(p[:, 0], p[:, 1]) - self.radius)
        return np.maximum(radial, np.maximum(np.abs(p[:, 2]) - self.height / 2, 0.0))

    def normals(self, p):
        n = np.column_stack([p[:, 0], p[:, 1], np.zeros(len(p))])
        return n / np.linalg.norm(n, axis=1, keepdims=True)


@dataclass(frozen=True)
class EllipsoidSurface:
    """``sum_k x_k^2 / a_k^2 = 1``; residual is ``|sqrt(sum x_k^2 / a_k^2) - 1|`` (dimensionless)."""

    axes: tuple = (1.0, 0.8, 0.6)

    def add_contact(self, prog: Program, x):
        d = 1.0 / np.asarray(self.axes, float) ** 2
        prog.add_eq(sum(d[k] * x[k] * x[k] for k in range(3)) - 1.0)
        c = prog.new_vars(3, "c")
        lam = prog.new_vars(1, "lam")[0]
        prog.add_eq([c[k] - lam * (d[k] * x[k]) for k in range(3)])
        prog.add_eq(c @ c - 1.0)
        prog.add_ineq(lam >= 0)
        return c

    def residual(self, p):
        return np.abs(np.sqrt(((p / np.asarray(self.axes)) ** 2).sum(axis=1)) - 1.0)

    def normals(self, p):
        n = p / np.asarray(self.axes, float) ** 2
        return n / np.linalg.norm(n, axis=1, keepdims=True)


def _facets(hull, tol=1e-9):
    """Merge qhull's coplanar simplices: ``(normals (F, 3), offsets (F,), vertex index lists)``."""
    eqs, groups = [], []
    for simplex, eq in zip(hull.simplices, hull.equations):
        for k, e in enumerate(eqs):
            if np.abs(e - eq).max() < tol:
                groups[k].update(int(v) for v in simplex)
                break
        else:
            eqs.append(eq)
            groups.append({int(v) for v in simplex})
    E = np.array(eqs)
    return E[:, :3], E[:, 3], [sorted(g) for g in groups]


class PolyhedronSurface:
    """Convex hull of ``vertices`` (m); contacts are allowed on the *shrunk facets* (eq. 15-17).

    Each facet polygon is scaled by ``1 - shrink`` about the centroid of its vertices
    (``0 < shrink < 1``); ``P_s = {x : A_s x <= b_s}`` is the convex hull of all shrunk facets
    (scipy ``ConvexHull``; rows normalized, duplicates merged). ``normals``/``offsets`` are the
    outward unit normals ``n_k`` and offsets ``d_k`` of the facets (``n_k' x + d_k <= 0`` inside).
    """

    def __init__(self, vertices, shrink: float = 0.1):
        V = np.asarray(vertices, float)
        if V.ndim != 2 or V.shape[1] != 3 or len(V) < 4 or not np.all(np.isfinite(V)):
            raise InputError("vertices must be a finite (N, 3) array with N >= 4")
        if not 0.0 < shrink < 1.0:
            raise InputError(f"shrink must be in (0, 1), got {shrink!r}")
        hull = ConvexHull(V)
        scale = float(np.abs(V).max())
        self.shrink = float(shrink)
        self.vertices = V[hull.vertices]
        self.normals_, self.offsets, groups = _facets(hull, 1e-9 * max(scale, 1.0))
        self.shrunk_facets = []
        for g in groups:
            P = V[g]
            ctr = P.mean(axis=0)
            self.shrunk_facets.append(ctr + (1.0 - shrink) * (P - ctr))
        hs = ConvexHull(np.vstack(self.shrunk_facets))
        n_s, d_s, _ = _facets(hs, 1e-9 * max(scale, 1.0))
        self.A_s, self.b_s = n_s, -d_s

    @property
    def n_facets(self) -> int:
        return len(self.offsets)

    def __repr__(self):
        return f"PolyhedronSurface({len(self.vertices)} vertices, {self.n_facets} facets, shrink={self.shrink})"

    def add_contact(self, prog: Program, x, c=None):
        """Eq. (15)-(17) and ``c' c = 1`` (redundant for a given ``c = R(z) c_0``; it tightens the relaxation)."""
        if c is None:
            c = prog.new_vars(3, "c")
        prog.add_eq(c @ c - 1.0)
        d = prog.new_vars(1, "d")[0]
        prog.add_eq(c @ x + d)  # (15)
        prog.add_ineq([-(c @ v) - d for v in self.vertices])  # (16)
        prog.add_ineq([self.b_s[k] - self.A_s[k] @ x for k in range(len(self.b_s))])  # (17)
        return c

    def _signed(self, p):
        return np.asarray(p, float) @ self.normals_.T + self.offsets  # (m, F): <= 0 inside

    def residual(self, p):
        """Distance to the boundary of the polyhedron (``|max_k n_k' p + d_k|``)."""
        return np.abs(self._signed(p).max(axis=1))

    def facet_of(self, p):
        return self._signed(p).argmax(axis=1)

    def normals(self, p):
        return self.normals_[self.facet_of(p)]

    def extra_check(self, points, solver_normals) -> dict:
        """Each point inside the shrunk facet of its facet; the solver's normal equals that facet's."""
        p = np.asarray(points, float)
        k = self.facet_of(p)
        s = self._signed(p)
        in_ps = (p @ self.A_s.T - self.b_s).max(axis=1)  # <= 0: inside P_s
        # inside P_s and on facet k's plane <=> inside the shrunk facet k (P_s meets the plane only there)
        second = np.sort(s, axis=1)[:, -2] if s.shape[1] > 1 else np.full(len(p), -np.inf)
        out = {"facets": [int(v) for v in k],
               "shrunk_polyhedron_violation": float(max(in_ps.max(), 0.0)),
               "unique_facet_gap": float(-second.max()),  # > 0: no other facet plane through the point
               }
        ok = out["shrunk_polyhedron_violation"] < SURFACE_TOL and out["unique_facet_gap"] > SURFACE_TOL
        if solver_normals is not None:
            err = float(np.abs(np.asarray(solver_normals, float) - self.normals_[k]).max())
            out["normal_error"] = err
            ok = ok and err < NORMAL_TOL
        out["passed"] = bool(ok)
        return out


def bipyramid(n: int, radius: float = 1.0, height: float = 1.0) -> np.ndarray:
    """Vertices of the regular ``n``-gonal bipyramid ("diamond"): ``n`` points on the unit circle in
    z = 0 and apexes at ``z = +-height``; its hull has exactly ``2 n`` triangular facets (n >= 3)."""
    if int(n) != n or n < 3:
        raise InputError(f"a bipyramid needs n >= 3, got {n!r}")
    t = 2 * np.pi * np.arange(int(n)) / int(n)
    ring = np.column_stack([radius * np.cos(t), radius * np.sin(t), np.zeros(int(n))])
    return np.vstack([ring, [[0.0, 0.0, height], [0.0, 0.0, -height]]])
