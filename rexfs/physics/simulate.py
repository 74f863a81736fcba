"""Each W_R vertex applied to the MuJoCo model of a grasp (:mod:`rexfs.physics.model`): hold or slip.

For vertex ``w_j`` the fingers push with the normal forces of rexfs's own plan -- Subproblem 2
(eq. 8, :func:`rexfs.search.common.evaluate`) of the problem the grasp was certified for, at the
grasp's contacts -- and the external wrench ``load * w_j`` acts on the object (``xfrc_applied``: world
frame, at the body's centre of mass, so W_R's moment about its origin ``p_o`` is moved there:
``m_c = m_o + (p_o - c) x f``). Both ramp in linearly over ``Settings.ramp`` and are held for
``Settings.hold``; the tangential forces are MuJoCo's friction alone (the plan's tangential forces are
not applied). The grasp **holds** when no contact slips: the tangential part of the displacement of the
object's material point at each contact stays below :data:`HOLD_SLIP` of the object's size ``L`` (the
unit scaling's length) over the run, and has stopped growing: over the hold's last
``Settings.creep_window`` it slipped (or turned about a contact normal) at less than
:data:`MAX_CREEP` L/s. The normal part -- the
fingers sinking into MuJoCo's soft contacts, which grows with the force -- is no slip and is left out;
the object's ``drift`` (largest displacement of its origin plus rotation angle times L) is reported
beside it. A slipping object keeps accelerating; a run
that is not recorded stops once it has slipped :data:`HOLD_SLIP`. Measured on the mustard bottle's
certified grasp (3 fingers, mu = 0.5, every vertex friction-tight): held, its contacts slip ~5e-7 L
and creep ~3e-7 L/s; with 1 % less friction they creep 1.2e-3 L/s after 0.3 s (8e-3 after 2 s) but
have slipped only 3e-4 L -- a slip threshold alone passed 3 % less friction in a 0.3 s hold, which
statics (:mod:`.statics`) rules out. The creep test separates the two by four orders of magnitude,
so the bisections resolve ~1 % of the scale and agree with statics there (tests/physics). MuJoCo's soft
contacts drift in proportion to the force they carry, whatever the friction: a random feasible grasp
of the power drill pressing 335 times harder than its optimum creeps 1e-4 L/s at its plan and at twice
its friction alike, 9e-7 L/s per unit of force, as the optimum's 6e-7. The creep limit is therefore
:data:`MAX_CREEP` times the vertex's largest pushed normal force where that exceeds 1 (internal
units; a 1 % friction deficit creeps 2.5e-3 L/s per unit of force). The creep counts the object's turn
about each contact normal too, since the end of the ramp (radians times the size, L = 1): a pair of
fingers twisting the object about the line through them moves neither contact point, and without it
a two-finger soft grasp "held" at a quarter of the friction statics needs.

A margin-certified grasp's plan balances the robust problem's vertices ``(1 + load_margin) w_j`` inside
the cones of ``mu (1 - friction_margin)`` (:mod:`rexfs.problem.margins`); the simulation's ``mu``
and ``load`` are factors of the *nominal* mu and W_R, so that grasp is expected to hold at ``mu x (1 -
friction_margin)`` and ``load x (1 + load_margin)``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .model import Settings, Spheres, require_mujoco

HOLD_SLIP = 1e-3  # the object holds while no contact slips more than this fraction of its size ...
MAX_CREEP = 1e-4  # ... and its slip grows slower than this (fractions of its size per second, per unit
# of the vertex's largest normal force where that exceeds 1) at the end
BISECTION_STEPS = 7  # each bisection's bracket shrinks 2^7 = 128 times (~1 %)
SCALE_CAP = 8.0  # the largest wrench scale looked for


@dataclass
class VertexRun:
    """One simulation: ``held``, the largest tangential ``slip`` at a contact and the object's ``drift``
    (fractions of the size; module docstring), its largest ``displacement`` (fraction of the size) and
    ``rotation`` (rad), MuJoCo's contact ``forces`` on the object at the end (m, 3; internal units, NaN
    for a lost contact), ``creep`` (the fastest growth, over the hold's last ``creep_window``, of
    the slip or of the turn about a contact normal, size per s; None when the run stopped early), the
    trajectory (``times`` s, ``slips``) when recorded."""

    held: bool
    slip: float
    drift: float
    displacement: float
    rotation: float
    forces: np.ndarray
    creep: float | None = None
    times: np.ndarray | None = None
    slips: np.ndarray | None = None


@dataclass
class Plan:
    """A grasp in internal units: contact ``points`` / outward ``normals`` (m, 3), nominal ``mu`` (m,),
    the nominal W_R ``vertices`` (l, 6, moments about the origin 0), the planned ``forces`` (l, m, 3) on
    the object and their ``rho`` (the largest planned force), the contact's ``condim`` and
    ``torsional_mu``, the object ``mesh`` (trimesh or None); ``origin`` / ``length``: where the internal
    frame sits in the problem's (a problem point ``x`` is ``(x - origin) / length`` here)."""

    points: np.ndarray
    normals: np.ndarray
    mu: np.ndarray
    vertices: np.ndarray
    forces: np.ndarray
    rho: float
    condim: int = 3
    torsional_mu: float = 0.0
    mesh: object = None
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    length: float = 1.0

    @property
    def normal_forces(self) -> np.ndarray:
        """(l, m): the planned normal forces, ``-f . n`` (they push along ``-n``)."""
        return -np.einsum("lmd,md->lm", self.forces, self.normals)


class Simulator:
    """The MuJoCo model of a :class:`Plan`, built once, run once per vertex and setting; ``fingers``
    what presses (:class:`~.model.Spheres` by default: its ``build``, ``reset``, ``control`` and ``describe``)."""

    def __init__(self, plan: Plan, settings: Settings = Settings(), fingers=None):
        self.mj = require_mujoco()
        self.plan, self.settings = plan, settings
        self.fingers_model = Spheres() if fingers is None else fingers
        self.model, self.xml, self.collision, geoms = self.fingers_model.build(plan, settings)
        self.data = self.mj.MjData(self.model)
        self.friction = self.model.pair_friction.copy()
        self.body = self.model.body("object").id
        self.fingers = [self.model.geom(g).id for g in geoms]
        self.runs = 0
        self.seconds = 0.0

    def run(self, j: int, *, load: float = 1.0, mu: float = 1.0, push: float = 1.0, record: bool = False,
            wrench=None) -> VertexRun:
        """Vertex ``j``: the wrench ``load * w_j`` (or ``wrench``, internal units), the fingers' planned
        normal forces of vertex ``j`` times ``push``, friction ``mu`` times the nominal (a soft finger's
        torsional coefficient too)."""
        t0 = time.perf_counter()
        mj, m, d, s = self.mj, self.model, self.data, self.settings
        m.pair_friction[:] = self.friction
        m.pair_friction[:, :3] *= mu
        self.fingers_model.reset(m, d)
        mj.mj_forward(m, d)
        w = self.plan.vertices[j] * load if wrench is None else np.asarray(wrench, float)
        fn = self.plan.normal_forces[j] * push
        x0, q0 = d.xpos[self.body].copy(), d.xquat[self.body].copy()
        P, N = self.plan.points, self.plan.normals  # the body frame is the world frame at t = 0
        steps = int(round((s.ramp + s.hold) / s.timestep))
        watch = steps - max(1, int(round(s.creep_window / s.timestep)))  # the step the creep is measured from
        every = max(1, steps // 400)
        times, slips = [], []
        slip = drift = disp = rot = 0.0
        start, creep = None, None
        scale = max(1.0, float(np.abs(fn).max(initial=0.0)))  # soft contacts drift with the force
        qdiff, turn, q_held = np.zeros(3), np.zeros(3), None
        for k in range(steps):
            ramp = min(1.0, d.time / s.ramp)
            self.fingers_model.control(m, d, ramp * fn)
            f, mo = ramp * w[:3], ramp * w[3:]
            d.xfrc_applied[self.body, :3] = f
            d.xfrc_applied[self.body, 3:] = mo + np.cross(d.xpos[self.body] - d.xipos[self.body], f)
            mj.mj_step(m, d)
            x = d.xpos[self.body]
            u = x + P @ d.xmat[self.body].reshape(3, 3).T - P  # the object's material contact points moved
            mj.mju_subQuat(qdiff, d.xquat[self.body], q0)
            dx, dr = float(np.linalg.norm(x - x0)), float(np.linalg.norm(qdiff))
            # the contacts' tangential slip; for the creep also the turn about each normal (x the size L = 1)
            # since the ramp ended: a pair of soft fingers twisting the object about the line through them
            # moves neither contact point
            if q_held is None and d.time >= s.ramp:
                q_held = d.xquat[self.body].copy()
            if q_held is not None:
                mj.mju_subQuat(turn, d.xquat[self.body], q_held)
            now = float(np.linalg.norm(u - np.einsum("md,md->m", u, N)[:, None] * N, axis=1).max())
            moving = np.r_[now, N @ turn]  # the slip and the twists about the normals, watched for creep
            slip, disp, rot, drift = max(slip, now), max(disp, dx), max(rot, dr), max(drift, dx + dr)
            if k == watch:
                start = (d.time, moving)
            elif k == steps - 1 and start is not None:
                creep = float(np.abs(moving - start[1]).max()) / (d.time - start[0])
            if record and k % every == 0:
                times.append(d.time)
                slips.append(now)
            if slip > HOLD_SLIP and not record:  # the slip is decided
                break
        self.runs += 1
        self.seconds += time.perf_counter() - t0
        held = slip <= HOLD_SLIP and creep is not None and creep < MAX_CREEP * scale
        return VertexRun(held, slip, drift, disp, rot, self.contact_forces(), creep,
                         np.array(times) if record else None, np.array(slips) if record else None)

    def contact_forces(self) -> np.ndarray:
        """(m, 3): the force each finger's contact applies to the object now (``mj_contactForce``: the
        contact frame's rows are the normal, from the finger to the object, and the tangents; the
        force on the second geom, the object, is the frame's transpose times it), in internal units."""
        out = np.full((len(self.fingers), 3), np.nan)
        local = np.zeros(6)
        for c in range(self.data.ncon):
            con = self.data.contact[c]
            i = self.fingers.index(con.geom1) if con.geom1 in self.fingers else self.fingers.index(con.geom2)
            self.mj.mj_contactForce(self.model, self.data, c, local)
            f = con.frame.reshape(3, 3).T @ local[:3]
            out[i] = np.where(np.isnan(out[i]), 0.0, out[i]) + (f if con.geom1 == self.fingers[i] else -f)
        return out


def largest_scale(held, *, lo: float = 0.0, hi: float = 1.0, cap: float = SCALE_CAP,
                  steps: int = BISECTION_STEPS) -> float:
    """The largest ``x`` with ``held(x)`` by bisection: ``hi`` doubled while it holds (up to ``cap``),
    then ``steps`` halvings of the bracket; ``lo`` is assumed to hold."""
    while held(hi):
        lo, hi = hi, 2 * hi
        if hi > cap:
            return lo
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if held(mid) else (lo, mid)
    return lo


def smallest_scale(held, *, lo: float = 0.0, hi: float = 1.0, steps: int = BISECTION_STEPS) -> float | None:
    """The smallest ``x`` in [lo, hi] with ``held(x)`` (bisection; held is assumed monotone): None when
    ``hi`` does not hold."""
    if not held(hi):
        return None
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if held(mid) else (mid, hi)
    return hi


@dataclass
class AllVertices:
    """``held(x)`` over every vertex, trying first the vertex that slipped last (bisections over all
    vertices cost one run per vertex only where they hold)."""

    sim: Simulator
    setting: callable
    order: list = field(default_factory=list)

    def __call__(self, x) -> bool:
        if not self.order:
            self.order = list(range(len(self.sim.plan.vertices)))
        for k, j in enumerate(self.order):
            if not self.sim.run(j, **self.setting(x)).held:
                self.order.insert(0, self.order.pop(k))
                return False
        return True
