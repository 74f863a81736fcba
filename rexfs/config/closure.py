"""The closure job's config (``job = "closure"``: force-closure synthesis, Dai-Majumdar-Tedrake
section 3.1) and the frozen :class:`ClosureSpec` it parses into::

    job = "closure"
    name = "sphere3"
    [closure]
    shape = "sphere"          # sphere | ellipsoid | cylinder | polyhedron
    radius = 1.0              # sphere, cylinder
    height = 2.0              # cylinder (side surface, |z| <= height / 2)
    semi_axes = [1.0, 0.8, 0.6]   # ellipsoid
    vertices = [[...], ...]   # polyhedron (convex hull); shrink = 0.2 keeps contacts off edges
    contacts = 3              # 1 ... 64
    mu = 0.5                  # > 0 (force closure needs friction)
    cone = "nonlinear"        # nonlinear (eq. 10-11) | linearized (eq. 12-14, cone_edges edges)
    cone_edges = 8            # 3 ... 1024
    seed = 0
    max_iter = 50
    force_balance_cuts = false
    restarts = 3              # attempts: randomized, then once deterministic, then randomized seeds
    [output]
    plot = true
"""

from dataclasses import dataclass
from pathlib import Path

from pydantic import Field, model_validator

from ..errors import InputError
from .common import (Boolean, ConeEdges, NonNegativeInt, OutputSection, Positive, PositiveInt, Section,
                     String, checked, choice, default_name, refuse, table, validate, vector, vectors)

MAX_CONTACTS = 64
SHAPE_KEYS = {"sphere": {"radius"}, "cylinder": {"radius", "height"}, "ellipsoid": {"semi_axes"},
              "polyhedron": {"vertices", "shrink"}}
Shape = choice(*SHAPE_KEYS)
Cone = choice("nonlinear", "linearized")
ClosureJob = choice("closure")


def _contacts(m: int) -> None:
    if m > MAX_CONTACTS:
        raise InputError(f"must be <= {MAX_CONTACTS} (the BMI lifts every pair of contact variables: its size grows "
                         f"as contacts^2), got {m}")


Contacts = checked(PositiveInt, _contacts, {"maximum": MAX_CONTACTS})


class ClosureSection(Section):
    """The shape and the synthesis options (rexfs.closure.synthesis.synthesize_closure)."""

    shape: Shape = Field(description="the surface: sphere, ellipsoid, cylinder or polyhedron")
    radius: Positive | None = Field(None, description="sphere, cylinder: the radius (m, default 1)")
    height: Positive | None = Field(None, description="cylinder: the side surface's height, |z| <= height / 2 "
                                    "(m, default 2)")
    semi_axes: vector(3) | None = Field(None, description="ellipsoid: the semi-axes (m, default [1, 0.8, 0.6])")
    vertices: vectors(3) | None = Field(None, description="polyhedron: points whose convex hull is the shape (m)")
    shrink: Positive | None = Field(None, description="polyhedron: each facet scaled by 1 - shrink about its "
                                    "centre, keeping contacts off the edges (below 1, default 0.2)")
    contacts: Contacts = Field(3, description="the number of contacts")
    mu: Positive = Field(0.5, description="the friction coefficient (force closure needs friction)")
    cone: Cone = Field("nonlinear", description="the friction cones: nonlinear (eq. 10-11) or linearized "
                       "(eq. 12-14, cone_edges edges)")
    cone_edges: ConeEdges = Field(8, description="the edges of the linearized cones and of the check's Q1 cones")
    seed: NonNegativeInt = Field(0, description="the first attempt's randomization seed (attempt k: seed + k)")
    max_iter: NonNegativeInt = Field(50, description="sequential-SDP iterations of Algorithm 1 per attempt")
    force_balance_cuts: Boolean = Field(False, description="add the valid cuts (sum_i f_i)_k f_jl = 0: a tighter "
                                        "relaxation, but inexact SDPs from 3 contacts on")
    restarts: PositiveInt = Field(3, description="attempts: randomized, then once without randomization, then "
                                  "randomized with new seeds")

    @model_validator(mode="after")
    def _shape_keys(self):
        geometric = {"radius", "height", "semi_axes", "vertices", "shrink"}
        found = [(k, f"not used by shape {self.shape!r}") for k in sorted(self.model_fields_set & geometric)
                 if k not in SHAPE_KEYS[self.shape]]
        if self.semi_axes is not None and min(self.semi_axes) <= 0:
            found.append(("semi_axes", "must be positive"))
        if self.shrink is not None and self.shrink >= 1:
            found.append(("shrink", "must be < 1"))
        if self.shape == "polyhedron" and self.vertices is None:
            found.append(("vertices", "required"))
        refuse(found)
        return self


class ClosureConfig(Section):
    """A closure config file (``job = "closure"``)."""

    name: String | None = Field(None, description="the run's name (default: the config file's stem)")
    job: ClosureJob = Field(description="what the config runs: force-closure synthesis")
    closure: ClosureSection = table("the shape and the synthesis options")
    output: OutputSection = table("what is written besides result.json")


@dataclass(frozen=True)
class ClosureSpec:
    """A parsed closure config: the shape, the synthesis options, whether to plot, and the document
    (echoed into ``result.json``)."""

    name: str
    source: str
    document: dict
    shape: object
    options: dict
    plot: bool


def _shape(c: ClosureSection, source: str):
    from ..closure.shapes import CylinderSurface, EllipsoidSurface, PolyhedronSurface, SphereSurface

    if c.shape == "sphere":
        return SphereSurface(1.0 if c.radius is None else c.radius)
    if c.shape == "cylinder":
        return CylinderSurface(1.0 if c.radius is None else c.radius, 2.0 if c.height is None else c.height)
    if c.shape == "ellipsoid":
        return EllipsoidSurface((1.0, 0.8, 0.6) if c.semi_axes is None else tuple(c.semi_axes))
    import numpy as np

    try:
        return PolyhedronSurface(np.array(c.vertices, dtype=float), 0.2 if c.shrink is None else c.shrink)
    except Exception as e:  # qhull: degenerate vertex sets
        raise InputError(f"not a 3D convex polyhedron: {e}", source=source, field="closure.vertices") from None


def parse_closure(doc: dict, source: str):
    """(shape, options, plot) of a closure config document; one InputError lists every problem."""
    m = validate(ClosureConfig, doc, source)
    shape = _shape(m.closure, source)
    c = m.closure
    opts = {"m": c.contacts, "mu": c.mu, "cone": c.cone, "n_edges": c.cone_edges, "seed": c.seed,
            "max_iter": c.max_iter, "force_balance_cuts": c.force_balance_cuts, "restarts": c.restarts}
    return shape, opts, m.output.plot


def parse(doc: dict, source: str, base_dir: Path, *, name: str | None = None) -> ClosureSpec:
    """The :class:`ClosureSpec` of a closure config (``name``: the default name, else the stem of ``source``)."""
    shape, opts, plot = parse_closure(doc, source)
    return ClosureSpec(doc.get("name", default_name(source, name)), source, doc, shape, opts, plot)
