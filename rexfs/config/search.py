"""TOML run configurations -> :class:`rexfs.problem.grasp_problem.GraspProblem`.

Every error names the file and the dotted field (``InputError``); unknown keys are errors, so a
typo never silently falls back to a default. Layout (all sections but ``[grasp]`` optional)::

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

    [grasp]
    fingers = 3
    mu = 0.3                    # used where candidates carry no mu
    contact = "point"           # point | frictionless | soft (rexfs.problem.contacts.CONTACT_MODELS)
    torsional_mu = 0.0          # soft finger only (metres)
    cone_edges = 16             # L, sides of the LPs' polyhedral cones

    [search]
    method = "auto"             # auto (= fast) | fast | paper | exhaustive | modified
    top = 1                     # the K best combinations (fast)
    jobs = 1                    # worker processes inside one fast search
    tol = 1e-6                  # relative optimality / tie tolerance
    criterion = "max"           # max (eq. 5) | total (section IV-A)
    progress = true             # progress lines on stderr

    [output]
    plot = true

    [refine]                    # continuous polishing of the optimum on its faces (rexfs.refine.polish)
    enabled = false
    method = "scp"              # scp (trust-region SOCPs, fast) | bmi (Algorithm 1 rounds, rexfs.refine.bmi_step)
    max_steps = 30
    time_limit = 60.0
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..problem import wrench_set as ws
from ..problem.candidates import Candidates, check_outward
from ..problem.contacts import CONTACT_MODELS, ContactModel
from ..errors import InputError
from ..problem.grasp_problem import GraspProblem
from ..validate import check_cone_edges, check_document_numbers

SECTIONS = {"name", "job", "object", "sampling", "candidates", "task", "grasp", "search", "output", "refine"}
REFINE_KEYS = {"enabled", "max_steps", "time_limit", "method"}
TASK_KEYS = {
    "vertices": {"type", "vertices", "origin", "scale"},
    "hull": {"type", "points", "origin", "scale"},
    "paper_planar": {"type", "s", "gamma", "g", "moment_ratio", "origin", "scale"},
    "paper_box": {"type", "s", "gamma", "g", "moment_ratio", "origin", "scale"},
    "gravity": {"type", "weight", "com", "region", "size", "sides", "origin", "scale"},
}
GRASP_KEYS = {"fingers", "mu", "contact", "torsional_mu", "cone_edges"}
SEARCH_KEYS = {"method", "tol", "criterion", "progress", "top", "jobs"}
OUTPUT_KEYS = {"plot"}
CANDIDATE_KEYS = {"file", "normals"}
NORMALS = ("auto", "outward", "inward")  # [candidates] normals: check | trust | flip on load
SWEEP_ONLY_KEYS = {"base", "grid", "cases"}  # a document with one of these is a sweep file


@dataclass(frozen=True)
class RunConfig:
    """A validated configuration: the problem plus how to run it."""

    name: str
    job: str
    problem: GraspProblem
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


class _Reader:
    """Typed access to a TOML table that reports errors with file and dotted field."""

    def __init__(self, table: dict, section: str, source: str):
        self.t, self.section, self.source = table, section, source

    def err(self, key, msg):
        return InputError(msg, source=self.source, field=f"{self.section}.{key}" if self.section else key)

    def allow(self, keys):
        for k in self.t:
            if k not in keys:
                raise self.err(k, f"unknown key (allowed: {', '.join(sorted(keys))})")

    def number(self, key, default=None, *, positive=False, nonneg=False, integer=False):
        if key not in self.t:
            if default is None:
                raise self.err(key, "required")
            return default
        v = self.t[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.err(key, f"must be a number, got {v!r}")
        if not math.isfinite(v):
            raise self.err(key, f"must be finite, got {v!r}")
        if integer and not float(v).is_integer():
            raise self.err(key, f"must be an integer, got {v!r}")
        if positive and not v > 0:
            raise self.err(key, f"must be > 0, got {v!r}")
        if nonneg and v < 0:
            raise self.err(key, f"must be >= 0, got {v!r}")
        return int(v) if integer else float(v)

    def string(self, key, default=None, choices=None):
        if key not in self.t:
            if default is None:
                raise self.err(key, "required")
            return default
        v = self.t[key]
        if not isinstance(v, str):
            raise self.err(key, f"must be a string, got {v!r}")
        if choices is not None and v not in choices:
            raise self.err(key, f"must be one of {', '.join(choices)}, got {v!r}")
        return v

    def boolean(self, key, default):
        v = self.t.get(key, default)
        if not isinstance(v, bool):
            raise self.err(key, f"must be true or false, got {v!r}")
        return v

    def array(self, key, *, ndim=None, width=None, default=None):
        if key not in self.t:
            if default is None:
                raise self.err(key, "required")
            return default
        v = self.t[key]
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise self.err(key, "must be an array of numbers") from None
        if ndim == 2 and a.ndim == 1 and width is not None and a.size == width:
            a = a[None, :]
        if ndim is not None and a.ndim != ndim:
            raise self.err(key, f"must be a {'list of vectors' if ndim == 2 else 'vector'}, got shape {a.shape}")
        if width is not None and a.shape[-1] != width:
            raise self.err(key, f"must have {width} components per entry, got {a.shape[-1]}")
        if a.size == 0:
            raise self.err(key, "must not be empty")
        if not np.isfinite(a).all():
            raise self.err(key, "contains a non-finite value")
        return a

    def table(self, key):
        v = self.t.get(key, {})
        if not isinstance(v, dict):
            raise InputError("must be a table", source=self.source, field=key)
        return v


def _wrench_set(task: dict, dim: int, geometry, source: str) -> ws.WrenchSet:
    r = _Reader(task, "task", source)
    D = 3 if dim == 2 else 6
    default_type = "vertices" if "vertices" in task else ("paper_planar" if dim == 2 else "paper_box")
    kind = r.string("type", default_type, tuple(TASK_KEYS))
    r.allow(TASK_KEYS[kind])
    origin = r.array("origin", ndim=1, width=dim, default=np.zeros(dim))
    if kind == "vertices":
        W = ws.from_vertices(r.array("vertices", ndim=2, width=D), origin)
    elif kind == "hull":
        W = ws.convex_hull(r.array("points", ndim=2, width=D), origin)
    elif kind in ("paper_planar", "paper_box"):
        if kind == "paper_planar" and dim != 2:
            raise r.err("type", "paper_planar is the 2D set of eq. (11); use paper_box in 3D")
        if kind == "paper_box" and dim != 3:
            raise r.err("type", "paper_box is the 3D set of eq. (12); use paper_planar in 2D")
        s = task.get("s", getattr(geometry, "measure", None))
        gamma = task.get("gamma", getattr(geometry, "gamma", None))
        if s is None or gamma is None:
            raise r.err("s", "give s and gamma, or an [object] to compute them from")
        r2 = _Reader({"s": s, "gamma": gamma}, "task", source)
        s, gamma = r2.number("s", positive=True), r2.number("gamma", positive=True)
        g = r.number("g", 0.01, positive=True)
        ratio = r.number("moment_ratio", 0.8, nonneg=True)
        build = ws.paper_planar if kind == "paper_planar" else ws.paper_box
        W = build(s, gamma, g=g, moment_ratio=ratio, origin=origin)
    else:  # gravity
        weight = r.array("weight", ndim=1, width=dim)
        com = r.array("com", ndim=1, width=dim, default=np.zeros(dim))
        region = r.string("region", "point", ("point", "segment", "box", "ball"))
        size = None
        if region == "ball":
            size = r.number("size", positive=True)
        elif region in ("segment", "box"):
            size = r.array("size", ndim=1, width=dim)
        sides = r.number("sides", 8, integer=True)
        if not 3 <= sides <= 1024:
            raise r.err("sides", f"must be between 3 and 1024 (the polygon circumscribing the moment disc), got {sides}")
        W = ws.gravity(weight, com, region=region, size=size, origin=origin, sides=sides)
    scale = r.number("scale", 1.0, positive=True)
    return W if scale == 1.0 else W.scaled(scale)


def parse_config(data: dict, *, source: str, base_dir: Path, name_default: str = "run") -> RunConfig:
    """Validate a parsed TOML document and build the problem."""
    check_document_numbers(data, source)
    top = _Reader(data, "", source)
    top.allow(SECTIONS)
    name = top.string("name", name_default)
    job = top.string("job", "search")
    if job != "search":  # the other job kinds have their own parsers (rexfs.jobs.JOBS)
        raise top.err("job", f"job {job!r} is not a search config (rexfs.jobs dispatches by job)")
    grasp = _Reader(top.table("grasp"), "grasp", source)
    grasp.allow(GRASP_KEYS)
    fingers = grasp.number("fingers", integer=True, positive=True)
    mu = grasp.number("mu", -1.0) if "mu" in grasp.t else None
    if mu is not None and mu < 0:
        raise grasp.err("mu", f"must be >= 0, got {mu!r}")
    edges = grasp.number("cone_edges", 16, integer=True)
    check_cone_edges(edges, source=source)
    contact = ContactModel(grasp.string("contact", "point", tuple(CONTACT_MODELS)),
                           grasp.number("torsional_mu", 0.0, nonneg=True), edges)

    geometry = None
    obj_spec = top.table("object")
    sampling = top.table("sampling")
    cand_spec = _Reader(top.table("candidates"), "candidates", source)
    cand_spec.allow(CANDIDATE_KEYS)
    normals = cand_spec.string("normals", "auto", NORMALS)
    if obj_spec:
        from ..geometry import build_object  # geometry is needed only when an object is given
        geometry = build_object(obj_spec, base_dir=base_dir, source=source, normals=normals)
    if "file" in cand_spec.t:
        f = cand_spec.string("file")
        try:
            candidates = Candidates.from_csv(base_dir / f, default_mu=mu, normals=normals)
        except InputError as e:
            raise InputError(e.detail, source=f"{source} -> {base_dir / f}",
                             field=e.field if e.field != "candidates.file" else "candidates.file") from None
    elif geometry is not None:
        from ..geometry import MeshObject, sample_candidates
        if normals == "inward" and not isinstance(geometry, MeshObject):
            raise cand_spec.err("normals", "inward applies to a [candidates] file or an [object] mesh (the other "
                                           "objects' normals are outward by construction)")
        if mu is None:
            raise grasp.err("mu", "required (sampled candidates carry no friction coefficient)")
        candidates = sample_candidates(geometry, sampling, mu, source=source)
        if normals == "auto":
            check_outward(candidates.points, candidates.normals, source=source, field="candidates.normals")
    else:
        raise InputError("give [candidates] file = ... or an [object]", source=source, field="candidates")
    if sampling and "file" in cand_spec.t:
        raise InputError("[sampling] has no effect with [candidates] file", source=source, field="sampling")

    W = _wrench_set(top.table("task"), candidates.dim, geometry, source)
    s = _Reader(top.table("search"), "search", source)
    s.allow(SEARCH_KEYS)
    from ..search import method_names
    method = s.string("method", "auto", method_names())
    tol = s.number("tol", 1e-6, positive=True)
    from ..search.common import TOL_MAX, TOL_MIN
    if not TOL_MIN <= tol <= TOL_MAX:
        raise s.err("tol", f"must lie in [{TOL_MIN:g}, {TOL_MAX:g}] (relative; below, the solvers cannot certify "
                           f"it; above, 'optimal' would stop meaning the optimum), got {tol!r}")
    criterion = s.string("criterion", "max", ("max", "total"))
    progress = s.boolean("progress", True)
    top_k = s.number("top", 1, integer=True, positive=True)
    search_jobs = s.number("jobs", 1, integer=True, positive=True)
    if top_k > 1 and method not in ("auto", "fast"):
        raise s.err("top", f"top > 1 needs method fast or auto, not {method!r}")
    out = _Reader(top.table("output"), "output", source)
    out.allow(OUTPUT_KEYS)
    plot = out.boolean("plot", True)
    rf = _Reader(top.table("refine"), "refine", source)
    rf.allow(REFINE_KEYS)
    refine = {}
    if rf.boolean("enabled", False):
        if candidates.dim != 3 or not contact.polishable:
            raise rf.err("enabled", "polishing needs 3D candidates and point contacts")
        refine = {"max_steps": rf.number("max_steps", 30, integer=True, positive=True),
                  "time_limit": rf.number("time_limit", 60.0, positive=True),
                  "method": rf.string("method", "scp", ("scp", "bmi"))}
    try:
        problem = GraspProblem(candidates, W, fingers, contact, name, geometry)
    except InputError as e:
        raise InputError(e.detail, source=source, field=e.field) from None
    return RunConfig(name, job, problem, method, top_k, tol, search_jobs, refine, criterion, progress, plot, None,
                     data)


def read_toml(path) -> dict:
    """A TOML file's document; a missing, non-UTF-8 or malformed file, or a number that is not finite
    or too large (:func:`rexfs.validate.check_document_numbers`), is an InputError naming it."""
    path = Path(path)
    if not path.is_file():
        raise InputError("config file not found" if not path.is_dir() else "is a folder, not a config file",
                         source=str(path))
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror or e}", source=str(path)) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(f"not UTF-8 text (byte 0x{raw[e.start]:02x} at offset {e.start}); TOML files must be "
                         "UTF-8", source=str(path)) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"invalid TOML: {e}", source=str(path)) from None
    except RecursionError:
        raise InputError("invalid TOML: nested too deeply", source=str(path)) from None
    check_document_numbers(data, str(path))
    return data


def is_sweep(doc: dict) -> bool:
    """Whether a TOML document is a sweep file (it has base, grid or cases), not a config."""
    return bool(SWEEP_ONLY_KEYS & set(doc))


def refuse_sweep(doc: dict, source: str) -> None:
    """A config reader's guard: a sweep file handed to ``rexfs run`` says which subcommand it needs."""
    if is_sweep(doc):
        raise InputError("this is a sweep file (it has base/grid/cases): use rexfs sweep", source=source)


def load_config(path) -> RunConfig:
    path = Path(path)
    source = str(path)
    data = read_toml(path)
    refuse_sweep(data, source)
    try:
        cfg = parse_config(data, source=source, base_dir=path.parent, name_default=path.stem)
    except InputError as e:
        if e.source is None:
            raise InputError(e.detail, source=source, field=e.field) from None
        raise
    return RunConfig(**{**cfg.__dict__, "path": path})


def load_problem(path) -> GraspProblem:
    return load_config(path).problem


def config_echo(cfg: RunConfig) -> dict[str, Any]:
    return {"path": str(cfg.path) if cfg.path else None, "document": cfg.raw}
