"""The grasp problem: candidates, the required external force set and the hand. Immutable.

``GraspProblem`` only describes and validates the data (REFS eq. 5): choose ``fingers`` of the
``candidates`` so that every wrench of ``wrench_set`` is balanced with the smallest largest contact
force. Searches read :attr:`GraspProblem.data`, the precomputed per-candidate arrays (a
:class:`rexfs.problem.grasp_map.GraspMap`).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from functools import cached_property
from math import comb
from typing import Any

from .candidates import Candidates
from .contacts import ContactModel
from ..errors import InputError
from .grasp_map import GraspMap
from .wrench_set import WrenchSet


@dataclass(frozen=True, eq=False)
class GraspProblem:
    candidates: Candidates
    wrench_set: WrenchSet
    fingers: int
    contact: ContactModel = field(default_factory=ContactModel)
    name: str = "problem"
    geometry: Any = None  # the object the candidates came from, for plots only

    def __post_init__(self):
        for name, cls in (("candidates", Candidates), ("wrench_set", WrenchSet), ("contact", ContactModel)):
            if not isinstance(getattr(self, name), cls):
                raise TypeError(f"GraspProblem: {name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
        if isinstance(self.fingers, bool) or not isinstance(self.fingers, numbers.Integral):
            raise TypeError(f"GraspProblem: fingers must be an integer, got {type(self.fingers).__name__} "
                            f"{self.fingers!r}")
        object.__setattr__(self, "fingers", int(self.fingers))
        if self.candidates.dim != self.wrench_set.dim:
            raise InputError(f"{self.candidates.dim}D candidates need wrench vertices with "
                             f"{3 if self.candidates.dim == 2 else 6} components, got {self.wrench_set.D}",
                             field="task.vertices")
        if self.fingers < 1:
            raise InputError(f"fingers must be a positive integer, got {self.fingers!r}", field="grasp.fingers")
        if self.fingers > self.candidates.n:
            raise InputError(f"fingers ({self.fingers}) exceeds the number of candidates ({self.candidates.n})",
                             field="grasp.fingers")
        self.contact.check_dim(self.candidates.dim, self.candidates.mu)

    @property
    def dim(self) -> int:
        return self.candidates.dim

    @property
    def combinations(self) -> int:
        """C(n, m), the number of contact combinations."""
        return comb(self.candidates.n, self.fingers)

    @cached_property
    def data(self) -> GraspMap:
        """The constant per-candidate arrays the searches index (:mod:`rexfs.problem.grasp_map`)."""
        return GraspMap(self.candidates, self.contact, self.wrench_set.origin)
