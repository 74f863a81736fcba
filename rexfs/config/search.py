"""The search job's config (``job = "search"``, the default): its schema and the frozen
:class:`RunConfig` it parses into (the problem built once).

Every problem is reported at once, naming the file and the dotted field (:mod:`rexfs.config.common`);
unknown keys are errors, so a typo never silently falls back to a default; ``rexfs schema search``
prints the schema as JSON Schema. Layout (all sections but ``[grasp]`` optional)::

    name = "example"            # default: the file's stem
    job = "search"              # what the config runs (rexfs.jobs.JOBS: search, closure, reach, grasp)

    [object]                    # geometry: see rexfs.geometry.build_object
    type = "paper_prism"
    [sampling]                  # how candidates are sampled on the object
    method = "grid"

    [candidates]                # or an explicit file (overrides sampling; relative to this file)
    file = "cands.csv"
    normals = "auto"            # auto (check they point out of the object; refuse if inward) |
                                #   outward (trust as given) | inward (flip on load); file or mesh

    [task]                      # the required external force set W_R
    type = "vertices"           # vertices | paper_planar | paper_box | gravity | hull (default:
    vertices = [[...], ...]     #   "vertices" if vertices are given, else paper_planar/paper_box)
    origin = [0, 0]             # moment reference point (default: the object frame's origin)
    scale = 1.0                 # multiplies every wrench
    load_margin = 0.0           # certify against (1 + load_margin) W_R (rexfs.problem.margins)

    [grasp]
    fingers = 3
    mu = 0.3                    # used where candidates carry no mu
    contact = "point"           # point | frictionless | soft (rexfs.problem.contacts.CONTACT_MODELS)
    torsional_mu = 0.0          # soft finger only (metres)
    cone_edges = 16             # L, sides of the LPs' polyhedral cones
    friction_margin = 0.0       # certify for every mu' in [mu (1 - friction_margin), mu]
    normal_tolerance_deg = 0.0  # certify for every normal within this angle (point contacts)
    position_tolerance = 0.0    # certify for every landing within this distance on the object's surface

    [search]
    method = "auto"             # auto (= fast) | fast | paper | exhaustive | modified
    top = 1                     # the K best combinations (fast)
    jobs = 1                    # worker processes inside one fast search
    tol = 1e-6                  # relative optimality / tie tolerance
    criterion = "max"           # max (eq. 5) | total (section IV-A)
    progress = true             # progress lines on stderr

    [output]
    plot = true

    [validate]                  # checks of the answer
    physics = false             # simulate it in MuJoCo: physics.json (rexfs.physics, extra "physics")

    [refine]                    # continuous polishing of the optimum on its faces (rexfs.refine.polish)
    enabled = false
    method = "scp"              # scp (trust-region SOCPs, fast) | bmi (Algorithm 1 rounds, rexfs.refine.bmi_step)
    max_steps = 30
    time_limit = 60.0
"""

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field, model_validator

from ..errors import InputError
from ..problem import wrench_set as ws
from ..problem.candidates import Candidates, check_outward
from ..problem.contacts import CONTACT_MODELS, ContactModel
from ..problem.grasp_problem import GraspProblem
from ..problem.margins import Margins, robust
from .common import (Boolean, ConeEdges, Integer, NonNegative, Number, OutputSection, Positive, PositiveInt,
                     PositiveOrVector, Problems, Section, String, checked, choice, choice_of, read_toml, refuse,
                     table, validate, vector, vectors)

TASK_KEYS = {
    "vertices": {"type", "vertices", "origin", "scale", "load_margin"},
    "hull": {"type", "points", "origin", "scale", "load_margin"},
    "paper_planar": {"type", "s", "gamma", "g", "moment_ratio", "origin", "scale", "load_margin"},
    "paper_box": {"type", "s", "gamma", "g", "moment_ratio", "origin", "scale", "load_margin"},
    "gravity": {"type", "weight", "com", "region", "size", "sides", "origin", "scale", "load_margin"},
    "lift": {"type", "mass", "com", "push", "pushes", "moment", "acceleration", "origin", "scale", "load_margin"},
}
NORMALS = ("auto", "outward", "inward")  # [candidates] normals: check | trust | flip on load
Region = choice("point", "segment", "box", "ball")  # the com region of a gravity task
Criterion = choice("max", "total")  # eq. 5 | section IV-A
RefineMethod = choice("scp", "bmi")
SearchJob = choice("search")


def _object_types() -> tuple[str, ...]:
    from ..geometry import OBJECT_KEYS

    return tuple(OBJECT_KEYS)


def _method_names() -> tuple[str, ...]:
    from ..search import method_names

    return method_names()


ObjectType = choice_of(_object_types)
Method = choice_of(_method_names)


def _tol_range() -> dict:
    from ..search.arguments import TOL_MAX, TOL_MIN

    return {"minimum": TOL_MIN, "maximum": TOL_MAX}


def _tol(tol: float) -> None:
    from ..search.arguments import TOL_MAX, TOL_MIN

    if not TOL_MIN <= tol <= TOL_MAX:
        raise InputError(f"must lie in [{TOL_MIN:g}, {TOL_MAX:g}] (relative; below, the solvers cannot certify "
                         f"it; above, 'optimal' would stop meaning the optimum), got {tol!r}")


def _sides(sides: int) -> None:
    if not 3 <= sides <= 1024:
        raise InputError(f"must be between 3 and 1024 (the polygon circumscribing the moment disc), got {sides}")


Sides = checked(Integer, _sides, {"minimum": 3, "maximum": 1024})
Tol = checked(Positive, _tol, _tol_range)


class ObjectSection(Section):
    """The geometry (rexfs.geometry.build_object, which checks the keys each type takes)."""

    type: ObjectType = Field(description="the object: outline, box, prism, cylinder, sphere, ellipsoid, mesh, or "
                             "one of the paper's (paper_prism, paper_case1, paper_case2)")
    vertices: list[list[Number]] | None = Field(None, description="outline, prism: the polygon's vertices "
                                                "[[x, y], ...], counter-clockwise (m)")
    extents: list[Number] | None = Field(None, description="box: its full side lengths [x, y, z] (m)")
    height: Number | None = Field(None, description="prism, cylinder: the height along z (m)")
    radius: Number | None = Field(None, description="cylinder, sphere: the radius (m)")
    semi_axes: list[Number] | None = Field(None, description="ellipsoid: the semi-axes [a, b, c] (m)")
    file: String | None = Field(None, description="mesh: the mesh file (STL, OBJ, PLY, ...), relative to the "
                                "config, or shared:<path> in the shared data folder")
    scale: Number | None = Field(None, description="mesh: the factor the file's coordinates are multiplied by "
                                 "(default 1)")
    centre: Boolean | None = Field(None, description="outline, prism, mesh: move the centroid to the origin "
                                   "(default: true for an outline or a prism, false for a mesh)")


class SamplingSection(Section):
    """How candidates are sampled on the object (rexfs.geometry.sample_candidates: the keys each method takes)."""

    method: String | None = Field(None, description="how candidates are placed: count or spacing (outlines), "
                                  "grid or uniform (box, prism), uniform (the others); default: the object's")
    count: Integer | None = Field(None, description="count, uniform: the number of candidates (an outline's "
                                  "split over its edges by length)")
    spacing: Number | None = Field(None, description="spacing: the distance between candidates along each edge "
                                   "of an outline (m)")
    margin: Number | None = Field(None, description="uniform: candidates kept at least this far from a face edge "
                                  "(cylinder: the rims; mesh: a sharp or open edge) (m)")
    corner_margin: Number | None = Field(None, description="outlines: the length kept free of candidates at both "
                                         "ends of every edge (m)")
    seed: Integer | None = Field(None, description="uniform: the random seed (the same seed, the same candidates; "
                                 "default 0)")
    cells: list[Integer] | None = Field(None, description="grid: the cells of each face, [along, across] (a box "
                                        "also [nx, ny, nz]); paper_prism: [along, across]")
    cap_pitch: Number | None = Field(None, description="grid, prism: the pitch of the square grid on the caps (m; "
                                     "default: the first side face's along-pitch)")
    sharp_angle_deg: Number | None = Field(None, description="mesh: the dihedral angle above which an edge is "
                                           "sharp, for margin (deg, default 30)")
    normal_smoothing: Number | None = Field(None, description="mesh: each normal replaced by the area-weighted "
                                            "mean normal of the surface within this radius (m)")
    max_normal_spread_deg: Number | None = Field(None, description="mesh: candidates dropped whose neighbourhood's "
                                                 "normals spread more than this (deg; radius normal_smoothing, else "
                                                 "2 % of the bounding-box diagonal)")


class CandidatesSection(Section):
    """An explicit candidate file (CSV, relative to the config), instead of sampling an object."""

    file: String | None = Field(None, description="a CSV with header x,y,nx,ny (2D) or x,y,z,nx,ny,nz (3D) and "
                                "optional mu and label columns, relative to the config")
    normals: choice(*NORMALS) = Field("auto", description="the normals' orientation: auto (refuse normals that "
                                      "point into the object), outward (trust them) or inward (flip them on load)")


class TaskSection(Section):
    """The required external force set W_R (rexfs.problem.wrench_set); the keys by type: TASK_KEYS."""

    type: choice(*TASK_KEYS) | None = Field(None, description="how W_R is given: vertices, hull, paper_planar, "
                                            "paper_box, gravity or lift (default: vertices when given, else the "
                                            "paper's set for the dimension)")
    vertices: vectors() | None = Field(None, description="vertices: W_R's vertices, each (fx, fy, m) in 2D or "
                                       "(fx, fy, fz, mx, my, mz) in 3D (N, N m), object frame")
    points: vectors() | None = Field(None, description="hull: wrenches whose convex hull is W_R (N, N m)")
    origin: vector() | None = Field(None, description="the point the moments are taken about (m, object frame; "
                                    "default its origin)")
    scale: Positive = Field(1.0, description="every wrench multiplied by this")
    s: Positive | None = Field(None, description="paper sets: the object's size s of eq. (11)-(12) (default: "
                                                 "from the [object])")
    gamma: Positive | None = Field(None, description="paper sets: the shape factor gamma of eq. (11)-(12) "
                                                     "(default: from the [object])")
    g: Positive = Field(0.01, description="paper sets: the force magnitude g of eq. (11)-(12) (N)")
    moment_ratio: NonNegative = Field(0.8, description="paper sets: the moment bound over g s (eq. 11-12)")
    weight: vector() | None = Field(None, description="gravity: the weight force F (N, object frame)")
    com: vector() | None = Field(None, description="gravity, lift: the centre of mass (m, object frame; default "
                                 "its origin)")
    region: Region = Field("point", description="gravity: where the centre of mass may be: point, segment, box, "
                           "ball")
    size: PositiveOrVector | None = Field(None, description="gravity: the region's size: a ball's radius, a "
                                          "segment's other end or a box's half extents (m)")
    sides: Sides = Field(8, description="gravity, ball region: the polygon circumscribing the moment disc")
    mass: NonNegative | None = Field(None, description="lift: the object's mass (kg); its weight acts along -z "
                                     "(-y in 2D)")
    push: NonNegative = Field(0.0, description="lift: a push of up to this (N) along +-x and +-y (+-x in 2D) at "
                              "the centre of mass")
    pushes: vectors() | None = Field(None, description="lift: push forces (N) instead of push: any force in the "
                                     "hull of 0 and these")
    moment: NonNegative = Field(0.0, description="lift: any extra moment with every component within +-moment "
                                "(N m)")
    acceleration: Positive = Field(9.81, description="lift: the gravitational acceleration (m/s^2)")
    load_margin: NonNegative = Field(0.0, description="a relative load margin: W_R scaled by 1 + load_margin "
                                     "(rexfs.problem.margins)")

    @model_validator(mode="after")
    def _keys(self):
        kind = self.kind(None)
        allowed = TASK_KEYS[kind] if kind else TASK_KEYS["paper_planar"]
        found = [(key, f"unknown key (allowed: {', '.join(sorted(allowed))})")
                 for key in sorted(self.model_fields_set - allowed)]
        need = {"vertices": "vertices", "hull": "points", "gravity": "weight", "lift": "mass"}.get(kind)
        refuse(found + ([(need, "required")] if need and getattr(self, need) is None else []))
        return self

    def kind(self, dim: int | None) -> str | None:
        """The type (its default by the presence of vertices and the dimension; None: 2D or 3D paper set)."""
        if self.type is not None or self.vertices is not None:
            return self.type or "vertices"
        return None if dim is None else ("paper_planar" if dim == 2 else "paper_box")


class GraspSection(Section):
    """The grasp: fingers and the contact model."""

    fingers: PositiveInt = Field(description="the number of fingers: the contacts chosen among the candidates")
    mu: NonNegative | None = Field(None, description="the friction coefficient of the candidates that carry none")
    contact: choice_of(lambda: tuple(CONTACT_MODELS)) = Field("point", description="the contact model "
                                                              "(rexfs.problem.contacts): point, frictionless or soft")
    torsional_mu: NonNegative = Field(0.0, description="soft contacts: the torsion resisted per newton of normal "
                                      "force (m)")
    cone_edges: ConeEdges = Field(16, description="L, the sides of the linear programs' polyhedral friction cones")
    friction_margin: Annotated[NonNegative, Field(lt=1)] = Field(0.0, description="certify for every mu' in "
                                                                 "[mu (1 - friction_margin), mu] "
                                                                 "(rexfs.problem.margins)")
    normal_tolerance_deg: Annotated[NonNegative, Field(lt=90)] = Field(0.0, description="point contacts: certify "
                                                                       "for every normal within this angle of the "
                                                                       "given one (deg)")
    position_tolerance: NonNegative = Field(0.0, description="point contacts: certify however each finger lands "
                                            "within this distance of its candidate on the surface (m)")
    position_normal_spread_deg: list[NonNegative] | None = Field(None, description="each candidate's normal "
                                                                 "spread within position_tolerance (deg): derived "
                                                                 "from the object, the resolved config records it")
    position_force_bound: Positive | None = Field(None, description="the position tolerance's force bound R (N): "
                                                  "derived by the search, the resolved config records it")


class SearchSection(Section):
    """How the certified search runs (rexfs.search.solve)."""

    method: Method = Field("auto", description="the search method (rexfs.search); auto: the best available, fast")
    top: PositiveInt = Field(1, description="the K best combinations, ranked (a method that ranks)")
    jobs: PositiveInt = Field(1, description="worker processes inside one search (a parallel method)")
    tol: Tol = Field(1e-6, description="the relative optimality and tie tolerance")
    criterion: Criterion = Field("max", description="what is minimized: max, the largest finger force (eq. 5), "
                                 "or total, the total-force criterion (section IV-A)")
    progress: Boolean = Field(True, description="progress lines on stderr")

    @model_validator(mode="after")
    def _top(self):
        from ..search.methods import choices

        if self.top > 1 and not choices()[self.method].ranking:
            ranking = ", ".join(k for k, m in choices().items() if m.ranking)
            refuse([("top", f"top > 1 needs a method that ranks ({ranking}), not {self.method!r}")])
        return self


class RefineSection(Section):
    """Continuous polishing of the optimum on its faces (rexfs.refine.polish)."""

    enabled: Boolean = Field(False, description="polish the optimum: its contacts slide on their faces to lower "
                             "rho (3D point contacts)")
    method: RefineMethod = Field("scp", description="scp (trust-region SOCPs, fast) or bmi (Algorithm 1 rounds, "
                                 "rexfs.refine.bmi_step)")
    max_steps: PositiveInt = Field(30, description="the most polishing steps (bmi: rounds)")
    time_limit: Positive = Field(60.0, description="the polishing's time limit (s)")


class ValidateSection(Section):
    """Checks run on the search's answer (rexfs.physics: the grasp simulated in MuJoCo, physics.json)."""

    physics: Boolean = Field(False, description="simulate the answer in MuJoCo: physics.json (the physics extra)")


class SearchSections(Section):
    """The sections of a search config (a grasp config has them too)."""

    object: ObjectSection | None = Field(None, description="the object's geometry (rexfs.geometry.build_object)")
    sampling: SamplingSection = table("how candidates are sampled on the object (the object's defaults)")
    candidates: CandidatesSection = table("an explicit candidate file instead of sampling an object")
    task: TaskSection = table("the required external wrench set W_R")
    grasp: GraspSection = table("the fingers and the contact model")
    search: SearchSection = table("how the certified search runs")
    output: OutputSection = table("what is written besides result.json")
    refine: RefineSection = table("continuous polishing of the optimum on its faces")


class SearchConfig(SearchSections):
    """A search config file (``job = "search"``, the default)."""

    name: String | None = Field(None, description="the run's name (default: the config file's stem)")
    job: SearchJob = Field("search", description="what the config runs: a certified grasp search")
    # the [validate] table (a field may not be named so: pydantic models have a validate method)
    checks: ValidateSection = Field(default={}, validate_default=True, alias="validate",
                                    description="checks of the search's answer")


SECTIONS = frozenset(f.alias or name for name, f in SearchConfig.model_fields.items())


@dataclass(frozen=True)
class RunConfig:
    """A validated configuration: the problem plus how to run it. ``problem`` is None while a position
    tolerance's force bound is still to be derived by a search (:func:`needs_force_bound`; the search job
    derives it, :func:`rexfs.jobs.force_bound.derive_force_bound`)."""

    name: str
    job: str
    problem: GraspProblem | None
    method: str = "auto"
    top: int = 1
    tol: float = 1e-6
    jobs: int = 1
    refine: dict = field(default_factory=dict)
    criterion: str = "max"
    progress: bool = True
    plot: bool = True
    path: Path | None = None
    raw: dict = field(default_factory=dict)
    margins: Margins = Margins()
    nominal: GraspProblem | None = None  # the problem as given; ``problem`` is it under the margins
    physics: bool = False  # [validate] physics: simulate the answer in MuJoCo (rexfs.physics)


@dataclass(frozen=True)
class SearchSpec:
    """A parsed search config; ``method`` / ``top``: the ``--method`` / ``--top`` overrides (None: the config's);
    ``dask``: the ``dask.distributed.Client`` of ``--dask`` that splits the search (None: this process)."""

    name: str
    config: RunConfig
    method: str | None = None
    top: int | None = None
    dask: object = None


def _width(problems: Problems, field: str, values, width: int):
    """``values`` as an array when its vectors have ``width`` components (else a problem, None)."""
    a = np.asarray(values, dtype=float)
    if a.shape[-1] != width:
        problems.add(field, f"must have {width} components per entry, got {a.shape[-1]}")
        return None
    return a


def _wrench_set(task: TaskSection, dim: int, geometry, problems: Problems) -> ws.WrenchSet | None:
    """W_R of a validated ``[task]`` for ``dim``-D candidates (None: the problems are recorded)."""
    found = len(problems.found)
    D = 3 if dim == 2 else 6
    kind = task.kind(dim)
    origin = np.zeros(dim) if task.origin is None else _width(problems, "task.origin", task.origin, dim)
    if kind == "paper_planar" and dim != 2:
        problems.add("task.type", "paper_planar is the 2D set of eq. (11); use paper_box in 3D")
    if kind == "paper_box" and dim != 3:
        problems.add("task.type", "paper_box is the 3D set of eq. (12); use paper_planar in 2D")
    if kind == "vertices":
        V = _width(problems, "task.vertices", task.vertices, D)
    elif kind == "hull":
        V = _width(problems, "task.points", task.points, D)
    elif kind in ("paper_planar", "paper_box"):
        s = getattr(geometry, "measure", None) if task.s is None else task.s
        gamma = getattr(geometry, "gamma", None) if task.gamma is None else task.gamma
        if s is None or gamma is None:
            problems.add("task.s", "give s and gamma, or an [object] to compute them from")
    elif kind == "lift":
        com = np.zeros(dim) if task.com is None else _width(problems, "task.com", task.com, dim)
        pushes = task.push if task.pushes is None else _width(problems, "task.pushes", task.pushes, dim)
    else:  # gravity
        weight = _width(problems, "task.weight", task.weight, dim)
        com = np.zeros(dim) if task.com is None else _width(problems, "task.com", task.com, dim)
        size = None if task.region == "point" else task.size  # ball: the radius; segment, box: the extents
        if task.region != "point" and size is None:
            problems.add("task.size", "required: the ball's radius" if task.region == "ball" else
                         f"required: the {task.region}'s {dim} extents")
        elif task.region == "ball" and not isinstance(size, float):
            problems.add("task.size", f"must be a number, got {size!r}")
        elif task.region in ("segment", "box") and not isinstance(size, list):
            problems.add("task.size", f"must be a vector of {dim} extents, got {size!r}")
        elif task.region in ("segment", "box"):
            size = _width(problems, "task.size", size, dim)
    if len(problems.found) > found:
        return None
    if kind == "vertices":
        W = ws.from_vertices(V, origin)
    elif kind == "hull":
        W = ws.convex_hull(V, origin)
    elif kind in ("paper_planar", "paper_box"):
        build = ws.paper_planar if kind == "paper_planar" else ws.paper_box
        W = build(float(s), float(gamma), g=task.g, moment_ratio=task.moment_ratio, origin=origin)
    elif kind == "lift":
        W = ws.WrenchSet.gravity(task.mass, com, pushes=pushes, moment=task.moment, g=task.acceleration,
                                 origin=origin)
    else:
        W = ws.gravity(weight, com, region=task.region, size=size, origin=origin, sides=task.sides)
    return W if task.scale == 1.0 else W.scaled(task.scale)


def _candidates(m: SearchSections, doc: dict, geometry, base_dir: Path, source: str) -> Candidates:
    """The candidates of a validated config: its file, or sampled on its object."""
    normals, mu = m.candidates.normals, m.grasp.mu
    if m.candidates.file is not None:
        f = base_dir / m.candidates.file
        try:
            return Candidates.from_csv(f, default_mu=mu, normals=normals)
        except InputError as e:
            raise InputError(e.detail, source=f"{source} -> {f}", field=e.field) from None
    if m.object is None:
        raise InputError("give [candidates] file = ... or an [object]", field="candidates")
    from ..geometry import MeshObject, sample_candidates
    if normals == "inward" and not isinstance(geometry, MeshObject):
        raise InputError("inward applies to a [candidates] file or an [object] mesh (the other objects' normals "
                         "are outward by construction)", field="candidates.normals")
    if mu is None:
        raise InputError("required (sampled candidates carry no friction coefficient)", field="grasp.mu")
    candidates = sample_candidates(geometry, doc.get("sampling", {}), mu, source=source)
    if normals == "auto":
        check_outward(candidates.points, candidates.normals, source=source, field="candidates.normals")
    return candidates


def build_problem(m: SearchSections, doc: dict, source: str, base_dir: Path, name: str,
                  problems: Problems) -> GraspProblem | None:
    """The problem of a validated config (None: the problems found are in ``problems``): the checks
    that need its values -- the object built, the candidates read or sampled, W_R of their dimension."""
    g = m.grasp
    contact = problems.attempt(ContactModel, g.contact, g.torsional_mu, g.cone_edges)
    geometry = None
    if m.object is not None:
        from ..geometry import build_object  # geometry is needed only when an object is given
        geometry = problems.attempt(build_object, doc["object"], base_dir=base_dir, source=source,
                                    normals=m.candidates.normals)
    failed = m.object is not None and geometry is None
    candidates = None if failed else problems.attempt(_candidates, m, doc, geometry, base_dir, source)
    if "sampling" in m.model_fields_set and m.candidates.file is not None:
        problems.add("sampling", "[sampling] has no effect with [candidates] file")
    W = None if candidates is None else _wrench_set(m.task, candidates.dim, geometry, problems)
    if m.refine.enabled and candidates is not None and contact is not None and (candidates.dim != 3 or
                                                                                 not contact.polishable):
        problems.add("refine.enabled", "polishing needs 3D candidates and point contacts")
    if problems.found:
        return None
    return problems.attempt(GraspProblem, candidates, W, g.fingers, contact, name, geometry)


def margins_of(m: SearchSections) -> Margins:
    """The certified margins a validated config states (rexfs.problem.margins); a position tolerance's
    spreads and force bound only where recorded (:func:`position_spreads` derives the spreads, the search
    job the force bound: :func:`rexfs.jobs.force_bound.derive_force_bound`)."""
    g = m.grasp
    return Margins(g.friction_margin, m.task.load_margin, g.normal_tolerance_deg, g.position_tolerance,
                   tuple(g.position_normal_spread_deg or ()), g.position_force_bound or 0.0)


def robust_problem(m: SearchSections, nominal: GraspProblem | None, problems: Problems) -> GraspProblem | None:
    """The problem the search solves: ``nominal`` under the config's margins (None: a problem recorded)."""
    return None if nominal is None else problems.attempt(robust, nominal, margins_of(m))


def surface_spread(problem: GraspProblem, distance: float) -> np.ndarray:
    """Each candidate's normal spread within ``distance`` on the surface of ``problem.geometry``
    (:func:`rexfs.problem.margins.normal_spread_deg`); the surface must be polyhedral, where the
    pieces' normals are the surface's (a curved primitive's tessellation is not)."""
    from ..problem.margins import normal_spread_deg

    g, c = problem.geometry, problem.candidates
    if g is None:
        raise InputError("needs the object's surface: give an [object] (the surface the fingers land on) or "
                         "grasp.position_normal_spread_deg per candidate", field="grasp.position_tolerance")
    if not getattr(g, "polyhedral", False):
        raise InputError(f"needs a polyhedral surface (an outline, prism, box or mesh), not a {type(g).__name__}: "
                         "a curved primitive's tessellation does not bound its normals", field="grasp.position_tolerance")
    if c.dim == 2:
        v = np.asarray(g.outline_vertices, float)
        return normal_spread_deg(c.points, c.normals, distance, segments=np.stack([v, np.roll(v, -1, axis=0)], 1))
    mesh = g.to_trimesh()
    return normal_spread_deg(c.points, c.normals, distance, triangles=np.asarray(mesh.triangles),
                             face_normals=np.asarray(mesh.face_normals))


POSITION_BOUND = "a position tolerance (its force bound R bounds the optimum only)"


def position_spreads(m: SearchSections, nominal: GraspProblem, margins: Margins) -> Margins:
    """``margins`` with the position tolerance's normal spreads (from the object's surface) where the
    config does not record them, after the checks of what a position tolerance needs: a method that
    certifies the optimum, criterion max, top 1, no polishing. The force bound R is derived by a search,
    in the job (:func:`rexfs.jobs.force_bound.derive_force_bound`), where the config does not record it."""
    from ..search.methods import check_method_optimal

    s = m.search
    check_method_optimal(s.method, field="search.method", why=POSITION_BOUND)
    for bad, why in ((s.criterion != "max", "criterion 'max' only (the moment error is bounded by the largest force)"),
                     (s.top > 1, "top = 1 only (each ranked combination would need its own force bound)"),
                     (m.refine.enabled, "no polishing (the polished contacts leave the candidates' spreads)")):
        if bad:
            raise InputError(f"needs {why}", field="grasp.position_tolerance")
    if not margins.normal_spread_deg:
        spread = surface_spread(nominal, margins.position_tolerance)
        margins = replace(margins, normal_spread_deg=tuple(float(a) for a in spread))
    return margins


def robust_config(m: SearchSections, nominal: GraspProblem | None, problems: Problems):
    """(margins, robust problem) of a validated config (None, None: a problem recorded). With a position
    tolerance whose force bound the config does not record, the problem is None: the search job derives
    R first (:func:`rexfs.jobs.force_bound.derive_force_bound`); the checks that need no R are made here, on
    its first problem, the margins without the position tolerance's moment box."""
    if nominal is None:
        return None, None
    margins = margins_of(m)
    if margins.position_tolerance > 0:
        margins = problems.attempt(position_spreads, m, nominal, margins)
    elif m.grasp.position_normal_spread_deg is not None or m.grasp.position_force_bound is not None:
        problems.add("grasp.position_tolerance", "position_normal_spread_deg and position_force_bound need "
                     "position_tolerance > 0")
        return None, None
    if margins is None:
        return None, None
    if needs_force_bound(margins):
        problems.attempt(robust, nominal, replace(margins, position_tolerance=0.0))
        return margins, None
    return margins, problems.attempt(robust, nominal, margins)


def needs_force_bound(margins: Margins) -> bool:
    """A position tolerance without its force bound R: the search job derives R before it searches."""
    return margins.position_tolerance > 0 and margins.force_bound == 0


def run_config(m: SearchSections, name: str, job: str, nominal: GraspProblem, problem: GraspProblem,
               doc: dict, margins: Margins | None = None) -> RunConfig:
    """The RunConfig of a validated config, its ``nominal`` problem and the robust ``problem`` searched
    (under ``margins``; default: those the config states)."""
    s, rf = m.search, m.refine
    refine = {"max_steps": rf.max_steps, "time_limit": rf.time_limit, "method": rf.method} if rf.enabled else {}
    return RunConfig(name, job, problem, s.method, s.top, s.tol, s.jobs, refine, s.criterion, s.progress,
                     m.output.plot, None, doc, margins_of(m) if margins is None else margins, nominal)


def parse_config(data: dict, *, source: str, base_dir: Path, name_default: str = "run") -> RunConfig:
    """Validate a parsed TOML document and build the problem; one InputError lists every problem."""
    m = validate(SearchConfig, data, source)
    name = m.name if m.name is not None else name_default
    problems = Problems(source)
    nominal = build_problem(m, data, source, Path(base_dir), name, problems)
    margins, problem = robust_config(m, nominal, problems)
    if m.checks.physics:
        from ..physics.model import require_mujoco

        problems.attempt(require_mujoco, "validate.physics")
        if nominal is not None and nominal.dim != 3:
            problems.add("validate.physics", "the physics check simulates 3D grasps only")
    problems.report()
    return replace(run_config(m, name, m.job, nominal, problem, data, margins), physics=m.checks.physics)


def parse(doc: dict, source: str, base_dir: Path, *, name: str | None = None) -> SearchSpec:
    """The :class:`SearchSpec` of a search config (``name``: the default name, else the stem of ``source``)."""
    cfg = parse_config(doc, source=source, base_dir=Path(base_dir), name_default=Path(source).stem if name is None
                       else name)
    return SearchSpec(cfg.name, replace(cfg, path=Path(source)))


def load_config(path) -> RunConfig:
    from .sweep import refuse_sweep

    path = Path(path)
    source = str(path)
    data = read_toml(path)
    refuse_sweep(data, source)
    cfg = parse_config(data, source=source, base_dir=path.parent, name_default=path.stem)
    return replace(cfg, path=path)


def load_problem(path) -> GraspProblem:
    """The :class:`~rexfs.problem.grasp_problem.GraspProblem` of the search config at ``path`` (TOML,
    see the README's config format; relative files against its folder). Numbers are in the config's
    units (SI by convention: m, N, N m). Raises :class:`~rexfs.errors.InputError` naming the field, also
    for a position tolerance whose force bound R the file does not record: R is derived by a search, which
    the search job runs (:func:`rexfs.jobs.force_bound.load_config` loads the config with it)."""
    cfg = load_config(path)
    if cfg.problem is None:
        raise InputError("the position tolerance's force bound R is derived by a search: load the config with "
                         "rexfs.jobs.force_bound.load_config, or record grasp.position_force_bound",
                         source=str(path), field="grasp.position_tolerance")
    return cfg.problem


def config_echo(cfg: RunConfig) -> dict[str, Any]:
    return {"path": str(cfg.path) if cfg.path else None, "document": cfg.raw}
