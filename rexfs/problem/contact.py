"""Contact models: how a finger may push on the object at a candidate.

Every contact is described in its *local frame* ``R = [n_in, t1, (t2)]`` (columns; ``n_in`` is the
inward normal, i.e. minus the candidate's outward normal). A contact's variables ``c`` are

==============  =====  ==========================================  =================================
model           d = 3  d = 2                                       constraint (exact)
==============  =====  ==========================================  =================================
``point``       (c_n, c_t1, c_t2)   (c_n, c_t)                     ||c_t|| <= mu c_n  (REFS eq. 3)
``frictionless`` (c_n,)             (c_n,)                          c_n >= 0
``soft``        (c_n, c_t1, c_t2, tau)      --                     ||(c_t, (mu / mu_t) tau)|| <= mu c_n
==============  =====  ==========================================  =================================

The force in the object frame is ``f = R c[:d]`` (``c[:1]`` for frictionless); its magnitude is the
norm of the force part, ``|f| = ||c_force||`` (torsion ``tau``, a moment about ``n_in`` in N m, is not a
force and does not count). The soft-finger model is the elliptic limit surface
``f_t^2 / mu^2 + tau^2 / mu_t^2 <= f_n^2`` (Howe and Cutkosky; the REFS paper's conclusion points to
Buss et al. for soft fingers); ``mu_t`` (``torsional_mu``, metres) is the torsional friction
coefficient.

Polyhedral cones for the linear programs of the REFS paper are given by *generators* (unit edge
vectors, eq. 10): ``circumscribed`` ones contain the exact cone (a relaxation: the Relaxed
Problem's lower bound), ``inscribed`` ones lie inside it (the Modified Relaxed Problem's feasible
upper bound, section IV-C).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..validate import check_cone_edges, check_number

MODELS = ("point", "frictionless", "soft")


@dataclass(frozen=True)
class ContactModel:
    """A contact model (see module docstring). ``edges`` is L, the number of sides of the polyhedral
    friction cones used by the linear programs (the paper uses L = 16 in 3D)."""

    kind: str = "point"
    torsional_mu: float = 0.0
    edges: int = 16

    def __post_init__(self):
        if isinstance(self.edges, bool) or not isinstance(self.edges, numbers.Integral):
            raise TypeError(f"ContactModel: edges must be an integer, got {type(self.edges).__name__} {self.edges!r}")
        check_cone_edges(self.edges)
        tmu = self.torsional_mu
        if isinstance(tmu, bool) or not isinstance(tmu, numbers.Real):
            raise TypeError(f"ContactModel: torsional_mu must be a number, got {type(tmu).__name__} {tmu!r}")
        check_number(tmu, field="grasp.torsional_mu")
        if tmu < 0:
            raise InputError(f"must be >= 0, got {tmu!r}", field="grasp.torsional_mu")
        if self.kind not in MODELS:
            raise InputError(f"unknown contact model {self.kind!r}; choose one of {', '.join(MODELS)}",
                             field="grasp.contact")
        if self.kind == "soft" and not self.torsional_mu > 0:
            raise InputError("soft-finger contact needs torsional_mu > 0", field="grasp.torsional_mu")

    def check_dim(self, dim: int, mu: np.ndarray) -> None:
        if self.kind == "soft" and dim != 3:
            raise InputError("soft-finger contacts need a 3D object", field="grasp.contact")
        if self.kind == "soft" and (np.asarray(mu) <= 0).any():
            raise InputError("soft-finger contacts need mu > 0 at every candidate", field="grasp.mu")

    def force_size(self, dim: int) -> int:
        """Number of force variables of one contact."""
        return 1 if self.kind == "frictionless" else dim

    def size(self, dim: int) -> int:
        """Number of variables of one contact (force plus torsion)."""
        return self.force_size(dim) + (1 if self.kind == "soft" else 0)

    def generators(self, mu: float, dim: int, kind: str) -> np.ndarray:
        """Unit edge vectors (size(dim), L') of a polyhedral cone in local coordinates.

        ``kind='circumscribed'`` contains the exact cone, ``kind='inscribed'`` is contained in it.
        In 2D the Coulomb cone is exactly the cone of its two edges (both kinds coincide).
        """
        if kind not in ("circumscribed", "inscribed"):
            raise ValueError(kind)
        if self.kind == "frictionless":
            return np.ones((1, 1))
        if dim == 2:
            g = np.array([[1.0, 1.0], [mu, -mu]])
            return g / np.linalg.norm(g, axis=0)
        L = self.edges
        theta = 2 * np.pi * np.arange(L) / L
        if self.kind == "point":
            r = mu / np.cos(np.pi / L) if kind == "circumscribed" else mu
            g = np.vstack([np.ones(L), r * np.cos(theta), r * np.sin(theta)])
        else:  # soft: cone over (polygon x torsion interval)
            shrink = 1.0 if kind == "circumscribed" else 1 / np.sqrt(2)
            r = (mu / np.cos(np.pi / L) if kind == "circumscribed" else mu) * shrink
            t = self.torsional_mu * shrink
            g = np.vstack([np.ones(2 * L), np.tile(r * np.cos(theta), 2), np.tile(r * np.sin(theta), 2),
                           np.repeat([t, -t], L)])
        return g / np.linalg.norm(g, axis=0)


def local_frames(normals: np.ndarray) -> np.ndarray:
    """Orthonormal contact frames (n, d, d), columns ``[n_in, t1, (t2)]`` with ``n_in = -normal``.

    In 2D ``t = (-n_in_y, n_in_x)`` (n_in rotated by +90 degrees); in 3D ``t1`` is the normalized
    projection of the world axis least aligned with ``n_in`` and ``t2 = n_in x t1`` (right-handed).
    """
    n_in = -np.asarray(normals, dtype=float)
    if n_in.shape[1] == 2:
        t = np.column_stack([-n_in[:, 1], n_in[:, 0]])
        return np.stack([n_in, t], axis=2)
    axis = np.zeros_like(n_in)
    axis[np.arange(len(n_in)), np.argmin(np.abs(n_in), axis=1)] = 1.0
    t1 = axis - (axis * n_in).sum(1, keepdims=True) * n_in
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n_in, t1)
    return np.stack([n_in, t1, t2], axis=2)
