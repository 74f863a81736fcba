"""``rexfs simulate``: the physics check of a grasp in MuJoCo (holds, slips, survival factors).

:func:`plan` turns a grasp of a problem into a :class:`~rexfs.physics.simulate.Plan` (the unit scaling
of :mod:`rexfs.problem.scaling`, the planned forces of Subproblem 2 at every vertex); :func:`check` runs
it: at every W_R vertex the run of the certified case -- friction ``mu (1 - friction_margin)``, the
wrench ``(1 + load_margin) w_j``, the nominal ones without margins -- (hold or slip, slip and drift,
MuJoCo's contact forces next to ours), the largest scale of that wrench that holds (bisection), and the
negative controls -- that friction x 0.5, that wrench x 1.5 and its sign flipped, each of which must
slip (a control that holds is flagged); then over all vertices the grasp's survival: the smallest
friction factor it holds at (at the certified load) and the largest load factor (at the certified
friction, from the certified load up: the fingers push the committed forces of the certified load, which
need not balance a smaller wrench inside the cones), beside the limits statics sets them
(:func:`statics_limits`). :func:`simulate_dir` re-derives the problem of a
search run folder as ``rexfs verify`` does (or of a robot grasp folder: spheres at the found
fingertips) and writes ``physics.json`` (:class:`PhysicsRun.to_dict`) and ``physics.png`` (the
contacts' slip against time, :mod:`rexfs.viz.physics_plot`) into it. This is the plan's own check:
the fingers press with the planned forces. The robot's whole hand, position-controlled, under the
same W_R is :func:`rexfs.physics.benchmark.wrench_test` (``benchmark.json``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..problem.margins import Margins
from ..problem.scaling import UnitScaling
from ..result import JobRecord, draw
from ..status import HELD, SLIPPED
from .model import Settings
from .simulate import BISECTION_STEPS, HOLD_SLIP, MAX_CREEP, AllVertices, Plan, Simulator, largest_scale, smallest_scale

PHYSICS = "physics.json"
PLOT = "physics.png"
FINGERS = ("spheres",)  # what presses in this check (the whole hand: rexfs.physics.benchmark)
CONTROLS = {"friction x 0.5": {"mu": 0.5}, "wrench x 1.5": {"load": 1.5}, "wrench sign flipped": {"load": -1.0}}


def condim(contact) -> int:
    """MuJoCo's contact dimension of a rexfs contact model: 1 (a force along the normal only), 4 (a
    force and a torsion: soft finger), else 3 (Coulomb point contact)."""
    return 1 if contact.force_size(3) == 1 else 4 if contact.torsion else 3


def plan(problem, contacts, *, nominal=None, mesh=None) -> tuple:
    """(:class:`Plan`, :class:`UnitScaling`, evaluation) of ``contacts`` of ``problem`` (the problem
    certified: robust under margins) in the unit scaling of the ``nominal`` problem (default:
    ``problem``), whose mu and W_R vertices the simulation's factors multiply; ``mesh``: the object's
    trimesh in the problem's frame (None: pads)."""
    from ..search.common import evaluate

    nominal = problem if nominal is None else nominal
    if problem.dim != 3:
        from ..errors import InputError

        raise InputError("the physics check is for 3D grasps (2D: a planar object has no MuJoCo body here)",
                         field="candidates")
    ev = evaluate(problem, contacts, total=False)
    if ev.status != "optimal":
        from ..errors import InputError

        raise InputError(f"the grasp has no plan: Subproblem 2 is {ev.status} at vertex {ev.worst_vertex}",
                         field="contacts")
    sc = UnitScaling.of(nominal)
    idx = list(ev.contacts)
    c, W = nominal.candidates, nominal.wrench_set
    if mesh is not None:
        mesh = mesh.copy()
        mesh.apply_translation(-W.origin)
        mesh.apply_scale(1.0 / sc.length)
    return Plan((c.points[idx] - W.origin) / sc.length, c.normals[idx], c.mu[idx], W.vertices * sc.wrench_factors,
                ev.forces / sc.force, ev.rho / sc.force, condim(problem.contact),
                nominal.contact.torsional_mu / sc.length, mesh, np.array(W.origin, float), sc.length), sc, ev


@dataclass
class Check:
    """The outcome of :func:`check` (internal units inside, physical in :meth:`to_dict`)."""

    plan: Plan
    scaling: UnitScaling
    contacts: tuple
    collision: list
    settings: Settings
    margins: Margins
    fingers: dict = field(default_factory=dict)
    vertices: list = field(default_factory=list)
    controls: dict = field(default_factory=dict)
    survival: dict = field(default_factory=dict)
    trajectories: dict = field(default_factory=dict)
    runs: int = 0
    seconds: float = 0.0

    @property
    def held(self) -> int:
        return sum(v["held"] for v in self.vertices)

    @property
    def status(self) -> str:
        return HELD if self.held == len(self.vertices) else SLIPPED

    @property
    def controls_held(self) -> list:
        """The controls that held at some vertex (flagged: a check that cannot fail is no check)."""
        return [name for name, c in self.controls.items() if c["held"]]

    def summary(self) -> dict:
        V = self.vertices
        scales = [v["largest_scale"] for v in V if v["largest_scale"] is not None]
        return {"status": self.status, "vertices": len(V), "held": self.held, "hold_rate": self.held / len(V),
                "largest_slip_held": max((v["slip"] for v in V if v["held"]), default=None),
                "largest_drift_held": max((v["drift"] for v in V if v["held"]), default=None),
                "force_error": max((v["force_error"] for v in V if v["held"] and v["force_error"] is not None),
                                   default=None),
                "smallest_largest_scale": min(scales) if scales else None,
                "median_largest_scale": float(np.median(scales)) if scales else None,
                "controls_slipped": {k: c["slipped"] for k, c in self.controls.items()},
                "controls_held": self.controls_held, "survival": self.survival}

    def to_dict(self) -> dict:
        F = self.scaling.force
        return {"contacts": list(self.contacts), "collision": self.collision, "fingers": self.fingers,
                **self.summary(),
                "hold_slip": HOLD_SLIP, "max_creep": MAX_CREEP, "settings": self.settings.to_dict(),
                "margins": {"friction": self.margins.friction, "load": self.margins.load,
                            "normal_tolerance_deg": self.margins.normal_tolerance_deg},
                "rho_planned": self.plan.rho * F,
                "per_vertex": [{**v, "mujoco_forces": (np.asarray(v["mujoco_forces"]) * F).tolist(),
                                "planned_forces": (np.asarray(v["planned_forces"]) * F).tolist()} for v in self.vertices],
                "controls": self.controls}


def check(problem, contacts, *, nominal=None, margins: Margins = Margins(), mesh=None,
          settings: Settings = Settings(), scales: bool = True, survival: bool = True, controls: bool = True,
          push=None, fingers=None) -> Check:
    """Simulate ``contacts`` of ``problem`` (module docstring). ``nominal``/``margins``: the problem as
    given and the margins it was certified under (the survival's friction factor is measured at load
    ``1 + margins.load``, its load factor at friction ``1 - margins.friction``); ``scales``: the
    per-vertex bisection of the largest wrench scale; ``survival``: the two bisections over all
    vertices; ``controls``: the negative controls; ``push`` (l,): factors of the planned normal forces
    per vertex (e.g. a force budget); ``fingers``: what presses (:class:`~.model.Spheres`, the default;
    any object with its ``build``, ``reset``, ``control`` and ``describe``)."""
    p, sc, ev = plan(problem, contacts, nominal=nominal, mesh=mesh)
    sim = Simulator(p, settings, fingers)
    out = Check(p, sc, tuple(ev.contacts), sim.collision, settings, margins, sim.fingers_model.describe())
    l = len(p.vertices)
    push = np.ones(l) if push is None else np.asarray(push, float)
    slipped = {name: 0 for name in CONTROLS}
    mu_at, load_at = 1.0 - margins.friction, 1.0 + margins.load  # the certified case
    for j in range(l):
        r = sim.run(j, push=push[j], record=True, mu=mu_at, load=load_at)
        out.trajectories[j] = (r.times, r.slips)
        err = float(np.nanmax(np.linalg.norm(r.forces - push[j] * p.forces[j], axis=1)) / p.rho) \
            if not np.isnan(r.forces).all() else None
        entry = {"vertex": j, "held": r.held, "slip": r.slip, "creep": r.creep, "drift": r.drift,
                 "displacement": r.displacement, "rotation": r.rotation, "force_error": err,
                 "mujoco_forces": np.nan_to_num(r.forces).tolist(), "planned_forces": (push[j] * p.forces[j]).tolist(),
                 "largest_scale": None}
        if scales:  # of the certified wrench; the committed forces hold an interval of scales around 1
            entry["largest_scale"] = largest_scale(
                lambda x: sim.run(j, mu=mu_at, load=x * load_at, push=push[j]).held, lo=1.0 if r.held else 0.0,
                hi=2.0 if r.held else 1.0)
        for name, setting in CONTROLS.items() if controls else ():
            c = sim.run(j, push=push[j], record=j == 0, mu=mu_at * setting.get("mu", 1.0),
                        load=load_at * setting.get("load", 1.0))
            slipped[name] += not c.held
            if j == 0:
                out.trajectories[name] = (c.times, c.slips)
        out.vertices.append(entry)
    out.controls = {name: {"slipped": k, "held": l - k, "of": l, **CONTROLS[name]} for name, k in slipped.items()
                    if controls}
    if survival:  # larger friction keeps the plan's cones; a load above the certified one may hold too
        mu_min = smallest_scale(AllVertices(sim, lambda x: {"mu": x, "load": load_at}))
        load_max = largest_scale(AllVertices(sim, lambda x: {"load": x, "mu": mu_at}), lo=load_at,
                                 hi=2 * load_at) if out.held == l else None
        out.survival = {"smallest_mu_factor": mu_min, "at_load_factor": load_at,
                        "friction_reduction": None if mu_min is None else 1.0 - mu_min,
                        "largest_load_factor": load_max, "at_mu_factor": mu_at,
                        "resolution": 2.0 ** -BISECTION_STEPS, "statics": statics_limits(p, push, mu_at, load_at)}
    out.runs, out.seconds = sim.runs, sim.seconds
    return out


def statics_limits(p: Plan, push, mu_at: float, load_at: float) -> dict:
    """What statics allows the survival (:mod:`.statics`): the least friction factor at which the pushed
    normal forces can hold every vertex at ``load_at``, and the largest load factor they can hold at
    ``mu_at`` (None: not even ``load_at``, within the cone solver's 1e-6). A simulated survival beyond
    them is a missed slip."""
    from .statics import friction_bound, load_bounds

    l = len(p.vertices)
    mu = max(friction_bound(p, j, load=load_at, push=push[j]) for j in range(l))
    spans = [load_bounds(p, j, mu=mu_at, push=push[j]) for j in range(l)]
    load = None if any(s is None or not s[0] - 1e-6 <= load_at <= s[1] + 1e-6 for s in spans) else \
        min(s[1] for s in spans)
    return {"smallest_mu_factor": mu if np.isfinite(mu) else None, "largest_load_factor": load,
            "what": "the limits of statics at the pushed normal forces (rexfs.physics.statics, Clarabel): no "
                    "friction below, no load above, can hold every vertex"}


def plot(path: Path, result: "Check", title: str) -> Path:
    """``physics.png`` of ``result`` (:func:`rexfs.viz.physics_plot.plot_physics`, the hold threshold
    :data:`~.simulate.HOLD_SLIP`)."""
    from ..viz.physics_plot import plot_physics

    return plot_physics(path, result, title, HOLD_SLIP)


@dataclass(repr=False)
class PhysicsRun(JobRecord):
    """The result of ``rexfs simulate`` (:mod:`rexfs.result`): the :class:`Check` of a run folder's
    grasp, where its problem came from (``source``: the folder, the problem digest, the object) and the
    wall time. :meth:`to_dict` is ``physics.json``."""

    name: str
    result: Check
    source: dict
    wall: float

    job = "simulate"

    @property
    def status(self) -> str:
        return self.result.status

    @property
    def message(self) -> str:
        s = self.result.summary()
        flagged = f"; CONTROL HELD (no check): {', '.join(s['controls_held'])}" if s["controls_held"] else ""
        return f"{s['held']}/{s['vertices']} W_R vertices held{flagged}"

    @property
    def counters(self) -> dict:
        return {"simulations": self.result.runs}

    @property
    def timings(self) -> dict:
        return {"simulate": self.result.seconds, "wall": self.wall}

    def facts(self) -> dict:
        return {"held": f"{self.result.held}/{len(self.result.vertices)}"}

    def to_dict(self) -> dict:
        return self.document({"status": self.status, "message": self.message, "source": self.source,
                              **self.result.to_dict()})


def object_mesh(result: dict):
    """(trimesh or None, what it is) of a search result's object: its config's ``[object]`` rebuilt
    (files relative to that config, from the ``config`` echo); None when the run had a candidate file
    or the object cannot be rebuilt (then the contacts collide with tangent pads, :mod:`.model`)."""
    from ..errors import InputError
    from ..geometry import build_object

    echo = result.get("config") or {}
    spec = (echo.get("document") or {}).get("object")
    if not spec:
        return None, "none: the run's candidates came from a file (tangent pads, inertia of a ball)"
    base = Path(echo["path"]).parent if echo.get("path") else Path(".")
    try:
        geometry = build_object(spec, base_dir=base, source=str(echo.get("path")))
        return geometry.to_trimesh(), f"{spec.get('type')} of {echo.get('path')}"
    except (InputError, AttributeError) as e:
        return None, f"none: the object could not be rebuilt ({e}; tangent pads, inertia of a ball)"


def simulate_dir(folder, *, settings: Settings = Settings(), scales: bool = True, survival: bool = True,
                 plot_file: bool = True, fingers: str | None = None) -> PhysicsRun:
    """The physics check of a search run folder: the problem re-derived from its ``config.toml`` +
    ``candidates.csv`` (the margins included) and required to have the digest ``result.json`` names, as
    ``rexfs verify`` does (:meth:`rexfs.problem.run_folder.RunFolder.search_config`); the claimed
    contacts simulated. A robot (``grasp``) run folder: :func:`_simulate_grasp` (spheres at the found
    fingertips). ``fingers``: None or ``"spheres"`` (:data:`FINGERS`); ``"hand"`` is an InputError
    pointing at the whole-hand wrench protocol (:func:`rexfs.physics.benchmark.run_protocol` with
    ``"wrench"``, ``rexfs simulate DIR``). Writes ``physics.json`` and ``physics.png`` into the folder
    (each atomically). InputError (one line) for a folder with nothing to simulate."""
    from ..errors import InputError
    from ..problem.run_folder import RunFolder

    t0 = time.perf_counter()
    run = RunFolder(folder)
    doc = run.result  # strict: a key twice, NaN, nested too deep ... an InputError naming it
    job = doc.get("job", "search")
    if fingers == "hand" and job == "grasp":
        raise InputError("the whole hand is simulated by the wrench protocol (rexfs simulate DIR; "
                         "rexfs.physics.benchmark.run_protocol(DIR, \"wrench\")): this check takes spheres",
                         source=run.where, field="fingers")
    if fingers == "hand":
        raise InputError("--fingers hand is for robot (grasp) results: a search result has no hand",
                         source=run.where, field="fingers")
    if fingers not in (None, *FINGERS):
        raise InputError(f"fingers must be one of {', '.join(FINGERS)}, not {fingers!r}", field="fingers")
    if job == "grasp":
        return _simulate_grasp(run, settings, scales, survival, plot_file, t0)
    if job != "search":
        raise InputError(f"nothing to simulate: a {job or 'non-search'} result (rexfs simulate takes a search or "
                         "grasp run folder)", source=run.where)
    contacts = doc.get("contacts")
    if doc.get("status") != "optimal" or not contacts:
        raise InputError(f"nothing to simulate: status {doc.get('status')!r} (no certified grasp)",
                         source=run.where, field="status")
    cfg = run.search_config()
    mesh, what = object_mesh(doc)
    res = check(cfg.problem, contacts, nominal=cfg.nominal, margins=cfg.margins, mesh=mesh, settings=settings,
                scales=scales, survival=survival)
    return write_physics(run.path, cfg.name, res, {"folder": str(run.path), "digest": doc["problem"]["digest"],
                                                   "object": what}, t0, plot_file=plot_file)


def _simulate_grasp(run, settings, scales, survival, plot_file, t0) -> PhysicsRun:
    """A robot (``grasp`` job) result (``run``: its :class:`~rexfs.problem.run_folder.RunFolder`): the
    chosen contact points and normals (polished ones included) mapped back into the object frame by
    ``object_pose`` (the pipeline's FK check puts the fingertips there within 1e-4 m) on the problem of
    the search sections of its config echo (the margins included; W_R turned into the object frame
    when the task is given in the world's), each with the mu of the nearest candidate; pressed by
    spheres at the found fingertip positions with the planned forces."""
    from ..errors import InputError
    from ..problem.candidates import Candidates
    from ..problem.margins import robust
    from ..problem.run_folder import task_in_object_frame, to_object_frame

    doc = run.result
    chosen = doc.get("chosen")
    if doc.get("status") != "reachable" or not chosen:
        raise InputError(f"nothing to simulate: status {doc.get('status')!r} (no reachable grasp)",
                         source=run.where, field="status")
    cfg = run.echoed_search()
    R, t = run.object_pose()
    points, normals = to_object_frame(R, t, chosen["contact_points"], chosen["contact_normals"])
    c = cfg.nominal.candidates
    near = np.linalg.norm(c.points[None] - points[:, None], axis=2).argmin(axis=1)
    nominal = replace(task_in_object_frame(run.echoed_scene(), cfg.nominal, R),
                      candidates=Candidates(points, normals, c.mu[near], source="fingertips", orientation="outward"), fingers=len(points))
    geometry = cfg.nominal.geometry
    mesh = geometry.to_trimesh() if hasattr(geometry, "to_trimesh") else None
    res = check(robust(nominal, cfg.margins), range(len(points)), nominal=nominal, margins=cfg.margins, mesh=mesh,
                settings=settings, scales=scales, survival=survival)
    document, source = run.echo()
    what = {"folder": str(run.path), "object": f"{document.get('object', {}).get('type')} of {source}",
            "fingertips": "spheres at the found fingertip positions (chosen contact points, object frame), "
                          "pressing with the planned forces: the plan's own check; the whole hand, "
                          "position-controlled: rexfs simulate DIR (benchmark.json)",
            "candidates_nearest": near.tolist()}
    return write_physics(run.path, cfg.name, res, what, t0, plot_file=plot_file)


def write_physics(folder: Path, name: str, res: Check, source: dict, t0: float, *, plot_file: bool = True
                  ) -> PhysicsRun:
    """Write ``physics.png`` (unless not ``plot_file``) and, last, ``physics.json`` of ``res`` into
    ``folder``, each atomically; ``t0``: ``time.perf_counter()`` at the start (the wall time)."""
    from ..io import write_json_atomic

    run = PhysicsRun(name, res, source, 0.0)
    if plot_file:
        files, run.plot_error = draw(folder / PLOT, lambda p: plot(p, res, f"{name}: MuJoCo ({res.fingers.get('fingers')}), contacts "
                                                                        f"{list(res.contacts)}"))
        run.files = dict(files)
        from ..viz.scene import PHYSICS_FILES, add_view, physics_scene  # the interactive view (physics.html)
        add_view(run, folder, lambda doc: physics_scene(doc, res.plan, res.scaling.length), PHYSICS_FILES)
    run.files = {"physics": PHYSICS, **run.files}
    run.wall = time.perf_counter() - t0
    write_json_atomic(folder / PHYSICS, run.to_dict())
    return run
