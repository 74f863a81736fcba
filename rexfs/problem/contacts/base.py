"""What every contact model provides, and the one registry of models (the config's ``grasp.contact``).

A contact's variables ``c`` live in its *local frame* ``R = [n_in, t1, (t2)]`` (columns; ``n_in`` is
the inward normal, minus the candidate's outward normal): the first ``force_size(d)`` are the force
(``f = R c[:kf]`` in the object frame, its magnitude ``|f| = ||c[:kf]||``), then a torsion ``tau``
(a moment about ``n_in``) when the model has one. Subproblem 2 (REFS eq. 8) constrains, per contact,
the local vector ``x = (phi, c)``:

* ``norm_rows``: ``|f| <= phi`` (criterion ``max``), and
* ``cone_rows``: ``c`` in the model's exact cone (REFS eq. 3 for Coulomb friction),

each a :class:`ConeRows`. The linear programs (eq. 10, section IV-C) use ``generators``: unit edge
vectors of a polyhedral cone that contains the exact one (``circumscribed``) or lies inside it
(``inscribed``). The fast search's dual bound uses ``support`` (:mod:`rexfs.search.support`).

``rexfs verify`` re-derives cone membership with the ``verifier_*`` methods: written in the object
frame from the model's definition, they share no code with the rows, generators or support above.

A model is one module: a frozen dataclass subclass with its ``kind`` default (its config name),
decorated with :func:`register`, and imported by :mod:`rexfs.problem.contacts`.
"""

from __future__ import annotations

import numbers
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ...errors import InputError
from ...validate import check_cone_edges, check_number

CONTACT_MODELS: dict[str, type["ContactModel"]] = {}  # grasp.contact -> model class
FITS = ("circumscribed", "inscribed")  # the polyhedral approximations of a cone (``generators``)


def normal_tangential(forces: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(f . n_in, |f - (f . n_in) n_in|) of forces (m, d) at outward normals (m, d): the verifier's view."""
    n_in = -normals
    fn = (forces * n_in).sum(1)
    return fn, np.linalg.norm(forces - fn[:, None] * n_in, axis=1)


def register(cls):
    """Class decorator: make a model available under its ``kind`` (``ContactModel(kind, ...)``, configs)."""
    CONTACT_MODELS[cls.kind] = cls
    return cls


@dataclass(frozen=True)
class ConeRows:
    """One cone ``s in K`` on a contact's local vector ``x = (phi, c)``: ``s = (const + mu * per_mu) x``
    with ``mu`` the candidate's friction coefficient. ``cone`` is ``"nonneg"`` (every ``s_r >= 0``) or
    ``"soc"`` (``s_0 >= ||s_1:||``). An entry is constant or proportional to mu, never both."""

    cone: str
    const: np.ndarray  # (rows, 1 + k)
    per_mu: np.ndarray  # (rows, 1 + k)


@dataclass(frozen=True)
class ContactModel(ABC):
    """A contact model: ``ContactModel(kind, torsional_mu, edges)`` builds the registered model named
    ``kind`` (``point``, ``frictionless``, ``soft``, ...). ``edges`` is L, the number of sides of the
    polyhedral friction cones of the linear programs (the paper uses L = 16 in 3D); ``torsional_mu``
    (m: the torsion a contact resists per newton of normal force, in N m / N) is read by the models
    with a torsion. Forces are those the finger applies to the object, pushing along the inward
    normal ``-n``; ``mu`` is the Coulomb coefficient ``|f_t| <= mu f_n`` (eq. 3, unitless).

    Class attributes a model sets: ``torsion`` (its variables end with one torsion), ``exact_support``
    (``support`` is the exact support value, so a dual proves the optimum; else an upper bound and
    an SOCP decides), ``polishable`` (:mod:`rexfs.refine` can slide its contacts), ``robust_normals``
    (its force set under a normal or position tolerance is a shrunk friction cone,
    :mod:`rexfs.problem.margins`)."""

    kind: str = "point"
    torsional_mu: float = 0.0
    edges: int = 16

    torsion: ClassVar[bool] = False
    exact_support: ClassVar[bool] = True
    polishable: ClassVar[bool] = False
    robust_normals: ClassVar[bool] = False

    def __new__(cls, kind: str = "point", *args, **kwargs):
        if cls is ContactModel:
            if kind not in CONTACT_MODELS:
                raise InputError(f"unknown contact model {kind!r}; choose one of {', '.join(CONTACT_MODELS)}",
                                 field="grasp.contact")
            cls = CONTACT_MODELS[kind]
        return super().__new__(cls)

    def __post_init__(self):
        if self.kind != type(self).kind:
            raise ValueError(f"{type(self).__name__} is the {type(self).kind!r} contact model, not {self.kind!r}")
        if isinstance(self.edges, bool) or not isinstance(self.edges, numbers.Integral):
            raise TypeError(f"ContactModel: edges must be an integer, got {type(self.edges).__name__} {self.edges!r}")
        check_cone_edges(self.edges)
        tmu = self.torsional_mu
        if isinstance(tmu, bool) or not isinstance(tmu, numbers.Real):
            raise TypeError(f"ContactModel: torsional_mu must be a number, got {type(tmu).__name__} {tmu!r}")
        check_number(tmu, field="grasp.torsional_mu")
        if tmu < 0:
            raise InputError(f"must be >= 0, got {tmu!r}", field="grasp.torsional_mu")

    # ---- the problem ------------------------------------------------------------------------------

    def check_dim(self, dim: int, mu: np.ndarray) -> None:
        """InputError if the model cannot be used with ``dim``-D candidates of friction ``mu``."""

    def to_config(self) -> dict:
        """The ``[grasp]`` entries that rebuild this model (:mod:`rexfs.problem.resolved`)."""
        return {"contact": self.kind, "cone_edges": self.edges}

    def scaled(self, length: float) -> "ContactModel":
        """The model in units where every length is divided by ``length`` (:mod:`rexfs.problem.scaling`)."""
        return self

    def force_size(self, dim: int) -> int:
        """Number of force variables of one contact."""
        return dim

    def size(self, dim: int) -> int:
        """Number of variables of one contact (force plus torsion)."""
        return self.force_size(dim) + self.torsion

    def wrench_blocks(self, G: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """(n, D, k): the wrench on the object is ``W_i c`` (eq. 2), from G (n, D, d) and the local
        frames (n, d, d)."""
        return G @ frames[:, :, : self.force_size(frames.shape[1])]

    # ---- the search's cones -----------------------------------------------------------------------

    def norm_rows(self, dim: int) -> ConeRows:
        """``|f| <= phi``: ``(phi, c[:kf])`` in a second-order cone."""
        k, kf = self.size(dim), self.force_size(dim)
        const = np.zeros((1 + kf, 1 + k))
        const[np.arange(1 + kf), np.arange(1 + kf)] = 1.0
        return ConeRows("soc", const, np.zeros_like(const))

    @abstractmethod
    def cone_rows(self, dim: int) -> ConeRows:
        """The exact cone of ``c``."""

    @abstractmethod
    def generators(self, mu: float, dim: int, fit: str) -> np.ndarray:
        """Unit edge vectors (size(dim), L') of a polyhedral cone in local coordinates that contains
        (``fit='circumscribed'``) or lies inside (``fit='inscribed'``) the exact cone."""

    @abstractmethod
    def support(self, g: np.ndarray, n_in: np.ndarray, mu: np.ndarray, y_moment: np.ndarray) -> np.ndarray:
        """sigma (n, K) = max { g . f : f in the cone, |f| <= 1 } (plus the torsion's share) for
        ``g = G_i^T y`` (n, K, d), inward normals (n, d), friction (n,) and the moment part of y (K, D - d)."""

    # ---- rexfs verify's own check (object frame) --------------------------------------------------

    @abstractmethod
    def verifier_violation(self, forces, torsions, normals, mu) -> np.ndarray:
        """(m,): by how much each force (m, d) (with its torsion (m,), or None) leaves its cone; <= 0 inside."""

    @abstractmethod
    def verifier_support(self, g, axis, mu: float, y_moment) -> np.ndarray:
        """(K,): sigma of one candidate (inward normal ``axis``) for ``g = G^T y`` (K, d)."""

    @abstractmethod
    def verifier_cones(self, n_in, mu: float) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """The cone of one contact on its object-frame force ``f`` (d,) and torsion ``tau``: a list of
        ``(cone, F, T)`` with ``s = F f + T tau`` in ``cone`` (``"zero"``, ``"nonneg"`` or ``"soc"``)."""
