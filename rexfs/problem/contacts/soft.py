"""Soft finger: the point contact's force plus a torsion ``tau`` (N m) about the inward normal,
``c = (c_n, c_t1, c_t2, tau)``, exact cone ``||(c_t, (mu / mu_t) tau)|| <= mu c_n`` -- the elliptic
limit surface ``f_t^2 / mu^2 + tau^2 / mu_t^2 <= f_n^2`` (Howe and Cutkosky; the REFS paper's
conclusion points to Buss et al. for soft fingers) with ``mu_t = torsional_mu`` (metres). 3D only.

Its support value is an upper bound (the torsion term is at most ``mu_t f_n <= mu_t``): the fast
search's bounds stay valid, if not exact, and an SOCP decides what they leave open.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ...errors import InputError
from .base import FITS, normal_tangential, register
from .point import PointContact


@register
@dataclass(frozen=True)
class SoftFinger(PointContact):
    kind: str = "soft"
    torsion = True
    exact_support = False
    polishable = False
    robust_normals = False  # the torsion axis moves with the normal: no soft-finger cone to shrink

    def __post_init__(self):
        super().__post_init__()
        if not self.torsional_mu > 0:
            raise InputError("soft-finger contact needs torsional_mu > 0", field="grasp.torsional_mu")

    def check_dim(self, dim, mu):
        if dim != 3:
            raise InputError("soft-finger contacts need a 3D object", field="grasp.contact")
        super().check_dim(dim, mu)  # mu >= MU_MIN

    def to_config(self):
        return {**super().to_config(), "torsional_mu": self.torsional_mu}

    def scaled(self, length):
        return replace(self, torsional_mu=self.torsional_mu / length)

    def wrench_blocks(self, G, frames):
        """The force's columns, then the torsion's ``(0, n_in)``."""
        tau = np.zeros((len(G), G.shape[1], 1))
        tau[:, 3:, 0] = frames[:, :, 0]
        return np.concatenate([super().wrench_blocks(G, frames), tau], axis=2)

    def cone_rows(self, dim):
        rows = super().cone_rows(dim)
        rows.per_mu[dim, 1 + dim] = 1.0 / self.torsional_mu
        return rows

    def generators(self, mu, dim, fit):
        """The cone over (L-gon x torsion interval); inscribed: both shrunk by 1/sqrt(2) so that the
        ellipse contains every corner."""
        if fit not in FITS:
            raise ValueError(fit)
        L = self.edges
        theta = 2 * np.pi * np.arange(L) / L
        shrink = 1.0 if fit == "circumscribed" else 1 / np.sqrt(2)
        r = self._radius(mu, fit) * shrink
        t = self.torsional_mu * shrink
        g = np.vstack([np.ones(2 * L), np.tile(r * np.cos(theta), 2), np.tile(r * np.sin(theta), 2),
                       np.repeat([t, -t], L)])
        return g / np.linalg.norm(g, axis=0)

    def support(self, g, n_in, mu, y_moment):
        """The point contact's plus ``|n_in . y_m| mu_t`` (an upper bound, module docstring)."""
        return super().support(g, n_in, mu, y_moment) + np.abs(np.einsum("kd,nd->nk", y_moment, n_in)) * self.torsional_mu

    def verifier_violation(self, forces, torsions, normals, mu):
        fn, ft = normal_tangential(forces, normals)
        return np.sqrt(ft ** 2 + (mu / self.torsional_mu * torsions) ** 2) - mu * fn

    def verifier_support(self, g, axis, mu, y_moment):
        return super().verifier_support(g, axis, mu, y_moment) + np.abs(y_moment @ axis) * self.torsional_mu

    def verifier_cones(self, n_in, mu):
        """``||(P f, (mu / mu_t) tau)|| <= mu n_in . f``."""
        (cone, F, T), = super().verifier_cones(n_in, mu)
        return [(cone, np.vstack([F, np.zeros(len(n_in))]), np.append(T, mu / self.torsional_mu))]
