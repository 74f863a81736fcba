"""The reach job's config (``job = "reach"``: palm-centre reachability of a robot, sec. 3.2 / 4.2 of
Dai-Majumdar-Tedrake) and the frozen :class:`ReachSpec` it parses into::

    job = "reach"
    name = "irb140_map"
    [robot]
    urdf = "arm.urdf"          # relative to this file; default: the built-in IRB140 + hand
    palm_link = "palm"         # the link whose frame origin is the palm centre
    # or a registered arm (rexfs.robots.models.MODELS, extra `robots`) with a hand on its flange:
    model = "ur5"              # ur5, ur10, panda
    hand = "allegro_right"     # allegro_right, allegro_left, panda_gripper (palm_link: the hand's palm)
    mount = {xyz = [0, 0, 0.095], rpy = [0, 0, 0]}   # the hand's root in the flange frame (m, deg)
    [reach]
    target = [0.5, 0.0, 0.4]   # one target (m, URDF base frame), or
    targets = [[...], ...]     # a list, or
    box_lower = [0.2, -0.3, 0.1]   # uniform samples in a box
    box_upper = [0.8, 0.3, 0.7]
    samples = 10000            # (at most 1,000,000 per run) or grid = [nx, ny, nz]: a regular grid over the box
    sample_seed = 0
    part = 0                   # this run answers samples part, part + parts, ... (sweeps split maps)
    parts = 1
    max_iter = 15              # sequential-SDP iterations per attempt
    restarts = 4               # attempts (new randomization seeds) after an `unknown`
    nonlinear_starts = 0       # > 0: also run scipy least-squares IK from this many random starts
    seed = 0
    [scene]                    # what the arm must clear besides itself (robot base frame)
    table_height = 0.0         # the half-space table_normal' x <= table_height (default: no table)
    table_normal = [0, 0, 1]
    obstacles = [{box = [0.1, 0.1, 0.3], xyz = [0.4, 0, 0.15]}]
    [collision]                # on by default: every reachable posture clears the scene and the robot itself
    enabled = true
    clearance = 0.001          # m, every link against the table and the obstacles
    self_collision = true
    starts = 6                 # least-squares IK postures the repair starts from when the BMI's cannot be repaired
    [output]
    plot = true
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import Field, model_validator

from ..errors import InputError
from .common import (Boolean, NonNegative, NonNegativeInt, Number, OutputSection, Positive, PositiveInt, Section,
                     String, checked, choice, default_name, refuse, table, validate, vector, vectors)

MAX_TARGETS = 1_000_000  # per run: the targets alone take 24 B each, and every one is an IK solve (~0.1-1 s)
ReachJob = choice("reach")


def _too_many(n: float) -> str:
    return (f"{n:.3g} targets: at most {MAX_TARGETS:,} per run ({n * 24 / 1e9:.3g} GB for the targets alone, and "
            "each is an IK solve of ~0.1-1 s); split a map over runs with part/parts or a sweep")


def _samples(n: int) -> None:
    if n > MAX_TARGETS:
        raise InputError(_too_many(n))


Samples = checked(PositiveInt, _samples, {"maximum": MAX_TARGETS})


class MountSection(Section):
    """The hand's root frame in the arm's flange frame (URDF convention; m, deg)."""

    xyz: vector(3) = Field((0.0, 0.0, 0.0), description="the hand root's position in the flange frame (m)")
    rpy: vector(3) = Field((0.0, 0.0, 0.0), description="the hand root's orientation in the flange frame "
                           "(degrees, URDF roll-pitch-yaw)")


class RobotSection(Section):
    """The robot: a URDF and its palm link (default: the built-in IRB140 + 3-finger hand), or a
    registered arm ``model`` with a ``hand`` model on its flange at ``mount``
    (rexfs.robots.models.MODELS; extra ``robots``)."""

    urdf: String | None = Field(None, description="the robot's URDF, relative to the config file (default: the "
                                "built-in IRB140 + 3-finger hand)")
    palm_link: String | None = Field(None, description="the link whose frame origin is the palm centre (default: "
                                     "the built-in robot's or the hand model's palm)")
    model: String | None = Field(None, description="a registered arm instead of urdf (rexfs.robots.models.MODELS: "
                                 "ur5, ur10, panda; extra robots)")
    hand: String | None = Field(None, description="a registered hand on the arm model's flange (allegro_right, "
                                "allegro_left, panda_gripper)")
    mount: MountSection | None = Field(None, description="where robot.hand's root is in the flange frame "
                                       "(default: at the flange)")

    @model_validator(mode="after")
    def _one_robot(self):
        found = []
        if self.model is not None and self.urdf is not None:
            found.append(("model", "give urdf (your own robot) or model, not both"))
        if self.hand is not None and self.model is None:
            found.append(("hand", "a hand model mounts on an arm model: give robot.model"))
        if self.mount is not None and self.hand is None:
            found.append(("mount", "places robot.hand: give robot.hand"))
        refuse(found)
        return self


class ReachSection(Section):
    """The targets (one of target, targets, box_lower/box_upper) and the IK options (rexfs.robots.ik)."""

    target: vector(3) | None = Field(None, description="one target of the palm centre (m, URDF base frame)")
    targets: vectors(3) | None = Field(None, description="a list of targets of the palm centre (m, URDF base "
                                       "frame)")
    box_lower: vector(3) | None = Field(None, description="the lower corner of a box of targets (m, URDF base "
                                        "frame)")
    box_upper: vector(3) | None = Field(None, description="the upper corner of the box of targets (m, URDF base "
                                        "frame)")
    samples: Samples | None = Field(None, description="targets drawn uniformly in the box (default 1000)")
    grid: vector(3) | None = Field(None, description="[nx, ny, nz]: a regular grid over the box, instead of "
                                   "samples")
    sample_seed: NonNegativeInt = Field(0, description="the random seed of the box's samples")
    part: NonNegativeInt = Field(0, description="this run answers the targets part, part + parts, ... (a map "
                                 "split over runs)")
    parts: PositiveInt = Field(1, description="the number of runs the targets are split over")
    max_iter: PositiveInt = Field(15, description="sequential-SDP iterations per IK attempt")
    restarts: PositiveInt = Field(4, description="IK attempts (new randomization seeds) after an unknown")
    nonlinear_starts: NonNegativeInt = Field(0, description="above 0: also run scipy least-squares IK from this "
                                             "many random starts")
    seed: NonNegativeInt = Field(0, description="the IK's randomization seed")

    @model_validator(mode="after")
    def _targets(self):
        found = []
        if sum(x is not None for x in (self.target, self.targets, self.box_lower)) != 1:
            found.append(("target", "give exactly one of target, targets, or box_lower/box_upper + samples"))
        elif self.box_lower is not None:
            if self.box_upper is None:
                found.append(("box_upper", "required with box_lower"))
            elif not np.all(np.array(self.box_upper) > np.array(self.box_lower)):
                found.append(("box_upper", "must exceed box_lower in every coordinate"))
            if self.grid is not None and self.samples is not None:
                found.append(("grid", "give samples or grid, not both"))
            elif self.grid is not None:
                g = np.array(self.grid)
                if not np.all((g >= 1) & (g == np.round(g))):
                    found.append(("grid", "must be three positive integers"))
                elif float(np.prod(g)) > MAX_TARGETS:
                    found.append(("grid", _too_many(float(np.prod(g)))))
        if self.part >= self.parts:
            found.append(("part", f"must be < parts = {self.parts}"))
        refuse(found)
        return self

    def points(self) -> np.ndarray:
        """Every target of the section ``(n, 3)`` (before splitting into parts)."""
        if self.target is not None:
            return np.array(self.target, dtype=float)[None, :]
        if self.targets is not None:
            return np.array(self.targets, dtype=float)
        lo, hi = np.array(self.box_lower, dtype=float), np.array(self.box_upper, dtype=float)
        if self.grid is not None:
            axes = [np.linspace(a, b, int(k)) if k > 1 else np.array([(a + b) / 2])
                    for a, b, k in zip(lo, hi, self.grid)]
            return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        rng = np.random.default_rng(self.sample_seed)
        return rng.uniform(lo, hi, size=(1000 if self.samples is None else self.samples, 3))


class ObstacleSection(Section):
    """A convex obstacle in the robot's base frame: a ``box`` (its size, m) or a ``mesh`` file (relative
    to the config; its convex pieces), placed by ``xyz`` (m) and ``rpy`` (degrees, URDF roll-pitch-yaw)."""

    box: vector(3) | None = Field(None, description="box size (m): x, y, z")
    mesh: String | None = Field(None, description="a mesh file (relative to the config), as its convex pieces")
    scale: Positive = Field(1.0, description="the mesh's scale factor")
    xyz: vector(3) = Field([0.0, 0.0, 0.0], description="the obstacle's frame origin in the robot base frame (m)")
    rpy: vector(3) = Field([0.0, 0.0, 0.0], description="the obstacle's orientation (degrees, roll-pitch-yaw)")


class ReachSceneSection(Section):
    """What the arm must clear besides itself (rexfs.collision.scene): a table and obstacles, as a grasp
    config's ``[scene]`` gives them (no object, no resting pose)."""

    table_height: Number | None = Field(None, description="the table top's height along table_normal (m, robot "
                                        "base frame); no table when left out")
    table_normal: vector(3) = Field([0.0, 0.0, 1.0], description="the table's upward normal (robot base frame)")
    obstacles: list[ObstacleSection] = Field([], description="convex obstacles the robot must clear")


class ReachCollisionSection(Section):
    """Collision avoidance (rexfs.collision): on by default for every robot; ``enabled = false`` turns it
    off, and the result then says so."""

    enabled: Boolean = Field(True, description="keep every link out of the table, the obstacles and the robot "
                             "itself in every reachable posture")
    clearance: NonNegative = Field(0.001, description="every link's least distance to the table and the "
                                   "obstacles (m)")
    self_collision: Boolean = Field(True, description="also keep the links apart from each other (adjacent links "
                                    "and the URDF's zero-posture overlaps excluded)")
    starts: NonNegativeInt = Field(6, description="when the repair finds no collision-free posture near the BMI's, "
                                   "least-squares IK postures (one random start each, rexfs.robots.nonlinear_ik) "
                                   "it starts from next; 0: the BMI's posture only")


class ReachConfig(Section):
    """A reach config file (``job = "reach"``)."""

    name: String | None = Field(None, description="the run's name (default: the config file's stem)")
    job: ReachJob = Field(description="what the config runs: palm-centre reachability of a robot")
    robot: RobotSection = table("the robot: a URDF and its palm link, or an arm model with a hand model")
    reach: ReachSection = table("the targets and the IK options (rexfs.robots.ik)")
    scene: ReachSceneSection = table("the table and the obstacles the arm must clear")
    collision: ReachCollisionSection = table("collision avoidance of every reachable posture (on by default)")
    output: OutputSection = table("what is written besides result.json")


@dataclass(frozen=True)
class ReachCollision:
    """A reach config's ``[collision]`` and ``[scene]`` (validated) and the folder its obstacle meshes
    are relative to: what :mod:`rexfs.robots.reach_collision` builds the scene from."""

    collision: ReachCollisionSection
    scene: ReachSceneSection
    base_dir: Path


@dataclass(frozen=True)
class ReachSpec:
    """A parsed reach config: what :func:`parse_reach` returns (the robot, loaded once, the targets of
    this part, the IK options) and the document (echoed into ``result.json``)."""

    name: str
    source: str
    document: dict
    parsed: tuple


def load_robot(robot: RobotSection, source: str, base_dir: Path | None = None):
    """(chain, palm_link, urdf path) of a validated ``[robot]`` table; a relative ``urdf`` is against
    ``base_dir`` (default: the folder of ``source``)."""
    from ..robots.chain import load_urdf
    from ..robots.models import BUILTIN_URDF, PALM_LINK

    if robot.model is not None:
        path, palm = _compose(robot, source)
    elif robot.urdf is None:
        path = BUILTIN_URDF
    else:
        path = Path(robot.urdf)
        if not path.is_absolute():
            path = (Path(source).parent if base_dir is None else Path(base_dir)) / path
    try:
        chain = load_urdf(path)
    except InputError as e:
        raise InputError(e.detail, source=source, field="robot.urdf") from None
    palm = robot.palm_link or (palm if robot.model is not None else PALM_LINK)
    if palm is None:
        raise InputError(f"model {robot.model!r} has no hand: name the palm link", source=source,
                         field="robot.palm_link")
    if palm not in chain.links:
        raise InputError(f"no link {palm!r} in {path} (links: {', '.join(chain.links)})", source=source,
                         field="robot.palm_link")
    return chain, palm, path


def _compose(robot: RobotSection, source: str):
    """(URDF file, the hand model's palm or None) of ``robot.model`` with ``robot.hand`` mounted
    (:func:`rexfs.robots.compose.compose`); InputError naming the field (a missing package: the extra)."""
    from ..robots.compose import Part, compose
    from ..robots.models import model, model_urdf

    try:
        arm = model(robot.model, "arm", "robot.model")
        hand = None if robot.hand is None else model(robot.hand, "hand", "robot.hand")
        field = "robot.model"
        parts = [Part(model_urdf(m), m.keep_below, m.drop_below) for m in (arm, hand) if m is not None]
        mount = robot.mount or MountSection()
        field = "robot.hand"
        name = arm.name + ("" if hand is None else f"+{hand.name}")
        path = compose(name, *parts, flange=arm.flange, mount=(mount.xyz, np.radians(mount.rpy)))
    except InputError as e:
        raise InputError(e.detail, source=source, field=e.field or field) from None
    return path, None if hand is None else hand.palm


def parse_reach(doc: dict, source: str, base_dir: Path | None = None):
    """(chain, palm, urdf path, targets of this part, their indices, IK options, nonlinear starts, plot,
    :class:`ReachCollision`) of a reach config document; one InputError lists every problem."""
    m = validate(ReachConfig, doc, source)
    robot = load_robot(m.robot, source, base_dir)
    r = m.reach
    T = r.points()
    idx = np.arange(len(T))[r.part::r.parts]
    opts = {"max_iter": r.max_iter, "restarts": r.restarts, "seed": r.seed}
    base = Path(source).parent if base_dir is None else Path(base_dir)
    return (*robot, T[idx], idx, opts, r.nonlinear_starts, m.output.plot, ReachCollision(m.collision, m.scene, base))


def parse(doc: dict, source: str, base_dir: Path, *, name: str | None = None) -> ReachSpec:
    """The :class:`ReachSpec` of a reach config (``name``: the default name, else the stem of ``source``)."""
    return ReachSpec(doc.get("name", default_name(source, name)), source, doc, parse_reach(doc, source, base_dir))
