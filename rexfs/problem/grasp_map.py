"""Grasp-map blocks (REFS eq. 2), precomputed once per problem.

Sign conventions: the contacts balance an external wrench ``w`` when ``sum_i G_i f_i = -w``
(eq. 2), where ``f_i`` is the force the finger applies *to the object* (pushing along the inward
normal) and moments are taken about the wrench set's ``origin`` ``p_o``:

* 3D: ``G_i = [I; [(p_i - p_o) x]]`` so ``G_i f = (f, (p_i - p_o) x f)``; wrenches are
  ``(fx, fy, fz, mx, my, mz)``.
* 2D: ``G_i f = (fx, fy, (p_x - o_x) f_y - (p_y - o_y) f_x)``; wrenches are ``(fx, fy, m)``.

A soft-finger contact adds the torsion ``tau`` about the inward normal: ``(0, tau n_in)``.

:class:`GraspMap` holds, per candidate, the local frame and the block ``W_i = G_i [R_i | tau]``
that maps the contact's local variables (see :mod:`rexfs.problem.contacts`) to a wrench, plus the world
force map and the generator blocks used by the linear programs. Search loops only index these
constant arrays (what pinocchio calls the Model; the solvers' buffers are its Data).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .candidates import Candidates
from .contacts import ContactModel
from .contacts.base import FITS


def wrench_dim(dim: int) -> int:
    return 3 if dim == 2 else 6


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


def grasp_matrices(points: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """G_i for every point: (n, D, d) (eq. 2)."""
    r = np.asarray(points, float) - np.asarray(origin, float)
    n, d = r.shape
    if d == 2:
        G = np.zeros((n, 3, 2))
        G[:, 0, 0] = G[:, 1, 1] = 1.0
        G[:, 2, 0] = -r[:, 1]
        G[:, 2, 1] = r[:, 0]
        return G
    G = np.zeros((n, 6, 3))
    G[:, 0, 0] = G[:, 1, 1] = G[:, 2, 2] = 1.0
    G[:, 3, 1], G[:, 3, 2] = -r[:, 2], r[:, 1]
    G[:, 4, 0], G[:, 4, 2] = r[:, 2], -r[:, 0]
    G[:, 5, 0], G[:, 5, 1] = -r[:, 1], r[:, 0]
    return G


@dataclass(frozen=True, eq=False)
class GraspMap:
    """Per-candidate constant arrays for one (candidates, contact model, moment origin)."""

    candidates: Candidates
    model: ContactModel
    origin: np.ndarray

    @property
    def dim(self) -> int:
        return self.candidates.dim

    @property
    def D(self) -> int:
        return wrench_dim(self.dim)

    @property
    def k(self) -> int:
        """Variables per contact."""
        return self.model.size(self.dim)

    @property
    def kf(self) -> int:
        """Force variables per contact."""
        return self.model.force_size(self.dim)

    @cached_property
    def frames(self) -> np.ndarray:
        """(n, d, d) local frames, columns [n_in, t1, (t2)]."""
        return local_frames(self.candidates.normals)

    @cached_property
    def force_map(self) -> np.ndarray:
        """(n, d, kf): world force = force_map[i] @ c[:kf]."""
        return self.frames[:, :, : self.kf]

    @cached_property
    def blocks(self) -> np.ndarray:
        """(n, D, k): wrench applied to the object = blocks[i] @ c."""
        W = self.model.wrench_blocks(grasp_matrices(self.candidates.points, self.origin), self.frames)
        W.setflags(write=False)
        return W

    def generator_blocks(self, fit: str) -> tuple[np.ndarray, np.ndarray]:
        """Polyhedral-cone blocks for the LPs: (wrench (n, D, L'), world force (n, d, L')) of the
        ``circumscribed`` or ``inscribed`` cones.

        A contact force of the LP is ``sum_l u_l * gen_l`` with ``u >= 0`` (eq. 10)."""
        return self._generator_blocks[fit]

    @cached_property
    def _generator_blocks(self) -> dict:
        out = {}
        mu = self.candidates.mu
        uniq, inverse = np.unique(mu, return_inverse=True)
        for fit in FITS:
            gens = [self.model.generators(m, self.dim, fit) for m in uniq]
            gen = np.stack(gens)[inverse]  # (n, k, L')
            out[fit] = (self.blocks @ gen, self.force_map @ gen[:, : self.kf, :])
        return out
