"""Frictionless contact: one variable ``c = (c_n,)``, the push along the inward normal, ``c_n >= 0``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import FITS, ConeRows, ContactModel, normal_tangential, register


@register
@dataclass(frozen=True)
class Frictionless(ContactModel):
    kind: str = "frictionless"

    def force_size(self, dim):
        return 1

    def norm_rows(self, dim):
        """``phi - c_n >= 0`` (``|f| = c_n``, as ``c_n >= 0``)."""
        return ConeRows("nonneg", np.array([[1.0, -1.0]]), np.zeros((1, 2)))

    def cone_rows(self, dim):
        return ConeRows("nonneg", np.array([[0.0, 1.0]]), np.zeros((1, 2)))

    def generators(self, mu, dim, fit):
        if fit not in FITS:
            raise ValueError(fit)
        return np.ones((1, 1))

    def support(self, g, n_in, mu, y_moment):
        """``max(0, g . n_in)``."""
        return np.maximum(np.einsum("nkd,nd->nk", g, n_in), 0.0)

    def verifier_violation(self, forces, torsions, normals, mu):
        fn, ft = normal_tangential(forces, normals)
        return np.maximum(ft, -fn)

    def verifier_support(self, g, axis, mu, y_moment):
        return np.maximum(g @ axis, 0.0)

    def verifier_cones(self, n_in, mu):
        """No tangential part, a nonnegative normal part."""
        d = len(n_in)
        return [("zero", np.eye(d) - np.outer(n_in, n_in), np.zeros(d)), ("nonneg", n_in[None, :], np.zeros(1))]
