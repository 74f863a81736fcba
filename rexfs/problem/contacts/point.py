"""Point contact with Coulomb friction: ``c = (c_n, c_t1, c_t2)`` (3D) or ``(c_n, c_t)`` (2D),
exact cone ``||c_t|| <= mu c_n`` (REFS eq. 3).

Friction below :data:`MU_MIN` is refused (:func:`check_friction`, called by every
:class:`~rexfs.problem.grasp_problem.GraspProblem`, so by every search method and ``rexfs.evaluate``).
The cone is what keeps ``c_n >= 0``, and only as well as the solver meets it: clarabel stops at a
cone residual of about ``1e-8`` (its ``tol_feas``, in the unit scaling of :mod:`rexfs.problem.scaling`),
so a finger may pull by up to ``1e-8 / mu`` of the force scale. At ``mu = 0`` the cone is the line
``c_t = 0`` with ``c_n`` of either sign, and at ``mu = 1e-12`` it is that line to the solver: the
methods' answers are then artefacts of the tolerance. At ``mu >= 1e-3`` the pull is at most ``1e-5``
of the force scale, and the methods agree with each other and with an LP
(tests/problem/test_frictionless.py). A contact without friction is the ``frictionless`` model, whose
ray ``c_n >= 0`` is a constraint of its own: exact in every method.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InputError
from .base import FITS, ConeRows, ContactModel, normal_tangential, register

MU_MIN = 1e-3  # the narrowest friction cone the solvers' tolerance keeps apart from a line (module docstring)


def check_friction(mu, kind: str) -> None:
    """InputError naming ``grasp.mu`` when a candidate's friction coefficient is below :data:`MU_MIN`
    (module docstring); ``kind`` names the contact model in the message."""
    mu = np.asarray(mu, dtype=float).reshape(-1)
    low = ~(mu >= MU_MIN)
    if low.any():
        k = int(np.argmax(low))
        raise InputError(f"{kind} contacts need mu >= {MU_MIN:g} at every candidate, got {mu[k]:.3g} at candidate "
                         f"{k} ({int(low.sum())} of {len(mu)} below): a narrower friction cone is a line to the "
                         "solvers, whose fingers may pull; use contact = \"frictionless\" for contacts without "
                         "friction (with margins, mu is tan(atan(mu (1 - friction_margin)) - normal_tolerance_deg))",
                         field="grasp.mu")


@register
@dataclass(frozen=True)
class PointContact(ContactModel):
    kind: str = "point"
    polishable = True
    robust_normals = True  # a tilted normal within the tolerance: the cone shrinks

    def check_dim(self, dim, mu):
        """Friction ``mu >= MU_MIN`` at every candidate (:func:`check_friction`)."""
        check_friction(mu, self.kind)

    def cone_rows(self, dim: int) -> ConeRows:
        """``(mu c_n, c_t[, ...]) in SOC``; the rows after ``c_t`` (a torsion) are the subclass's."""
        k = self.size(dim)
        const, per_mu = np.zeros((k, 1 + k)), np.zeros((k, 1 + k))
        per_mu[0, 1] = 1.0
        const[np.arange(1, dim), np.arange(2, dim + 1)] = 1.0
        return ConeRows("soc", const, per_mu)

    def _radius(self, mu: float, fit: str) -> float:
        """The L-gon's radius: circumscribed about the circle of radius mu, or inscribed in it."""
        return mu / np.cos(np.pi / self.edges) if fit == "circumscribed" else mu

    def generators(self, mu: float, dim: int, fit: str) -> np.ndarray:
        """In 2D the Coulomb cone is exactly the cone of its two edges (both fits coincide); in 3D the
        cone over the L-gon of :meth:`_radius` (eq. 10)."""
        if fit not in FITS:
            raise ValueError(fit)
        if dim == 2:
            g = np.array([[1.0, 1.0], [mu, -mu]])
            return g / np.linalg.norm(g, axis=0)
        L = self.edges
        theta = 2 * np.pi * np.arange(L) / L
        r = self._radius(mu, fit)
        g = np.vstack([np.ones(L), r * np.cos(theta), r * np.sin(theta)])
        return g / np.linalg.norm(g, axis=0)

    def support(self, g, n_in, mu, y_moment):
        """``|g|`` if ``g_t <= mu g_n`` (g inside the cone), else ``max(0, (g_n + mu g_t) / sqrt(1 + mu^2))``
        (``|g| cos(angle - atan mu)``), with ``g_n = g . n_in``, ``g_t = |g - g_n n_in|``."""
        from ._compiled import coulomb_support  # one compiled pass (numpy made a dozen over (n, K))

        f = np.ascontiguousarray
        return coulomb_support(f(g, float), f(n_in, float), f(np.broadcast_to(mu, len(n_in)), float))

    def verifier_violation(self, forces, torsions, normals, mu):
        fn, ft = normal_tangential(forces, normals)
        return ft - mu * fn

    def verifier_support(self, g, axis, mu, y_moment):
        """From the angle between g and the cone's axis: ``|g| cos(max(angle - atan mu, 0))``, floored at 0."""
        gl = np.linalg.norm(g, axis=1)
        cosang = np.clip((g @ axis) / np.where(gl > 0, gl, 1.0), -1.0, 1.0)
        excess = np.arccos(cosang) - np.arctan(mu)
        return gl * np.maximum(np.cos(np.maximum(excess, 0.0)), 0.0)

    def verifier_cones(self, n_in, mu):
        """``||P f|| <= mu n_in . f`` with ``P`` the projection on the tangent plane."""
        d = len(n_in)
        F = np.vstack([mu * n_in, np.eye(d) - np.outer(n_in, n_in)])
        return [("soc", F, np.zeros(1 + d))]
