"""The grasp job's config (``job = "grasp"``: candidates -> certified search (top K) -> polish ->
reachability with an arm and a hand, :mod:`rexfs.robots.pipeline`) and the frozen
:class:`GraspSpec` it parses into::

    job = "grasp"
    name = "cylinder"
    [object] / [sampling] / [task] / [grasp] / [search] / [refine]   # as for a search config
    [robot]                               # as for a reach config
    urdf = "..."                          # default: the built-in IRB140 + 3-finger hand
    palm_link = "palm"                    # or model / hand / mount (rexfs.robots.models.MODELS)
    [hand]                                # fingertips of a model hand or a URDF (rexfs.robots.fingertips)
    fingertips = "collision"              # the fingers' collision spheres / box faces, or "points"
    fingers = [{link = "link_3.0_tip"}, ...]   # default: the hand model's; {link, collision, normal, point}
    [pipeline]
    object_position = [0.5, 0.0, 0.08]    # object frame origin in the robot base frame (m)
    object_rpy = [0.0, 0.0, 0.0]          # object frame orientation (deg, URDF roll-pitch-yaw)
    candidate_labels = [0]                # keep only these faces (e.g. the cylinder's side)
    top = 10                              # combinations checked, best first (default: search.top, else 10)
    palm_halfspaces = [[0, 0, 1, 0.2]]    # h' p_palm >= d (world): e.g. the palm above the object
    hand_attempts = 3                     # palm poses tried per finger assignment
    assignments = 6                       # finger assignments tried per combination (default: all)
    finger_links = ["finger_a_distal", ...]   # default: the built-in hand's faces
    max_iter = 20                         # sequential-SDP iterations of each reachability BMI
    restarts = 4
    finger_clearance = 0.005              # m: each finger's joint frames outside its contact's tangent plane
"""

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pydantic import Field

from ..errors import InputError

from .common import (Boolean, Integer, NonNegative, NonNegativeInt, Number, Positive, PositiveInt, Problems, Section,
                     Share, String, choice, default_name, table, validate, vector, vectors)
from .reach import ObstacleSection, RobotSection, load_robot
from .search import RunConfig, SearchSections, build_problem, robust_problem, run_config

GraspJobKind = choice("grasp")
FingertipMode = choice("collision", "points")
HandSearch = choice("floating", "bmi")
PipelineOrder = choice("rank", "random")
TaskFrame = choice("object", "world")


class PipelineSection(Section):
    """Where the object is for the robot, and how reachability is tried (rexfs.robots.pipeline)."""

    object_position: vector(3) | None = Field(None, description="the object frame's origin in the robot base "
                                              "frame (m; default: the base frame's origin)")
    object_rpy: vector(3) | None = Field(None, description="the object frame's orientation in the robot base frame "
                                         "(degrees, URDF roll-pitch-yaw)")
    candidate_labels: list[Integer] | None = Field(None, description="keep only the candidates with these labels "
                                                   "(faces), e.g. a cylinder's side")
    top: PositiveInt | None = Field(None, description="the combinations checked for reachability, best first "
                                    "(default: search.top when given, else 10)")
    palm_halfspaces: vectors(4) | None = Field(None, description="rows [hx, hy, hz, d]: h' p_palm >= d in the robot "
                                               "base frame (m), e.g. the palm above the object")
    hand_attempts: PositiveInt = Field(3, description="palm poses the hand BMI tries per finger assignment "
                                       "(new seeds)")
    assignments: PositiveInt | None = Field(None, description="finger assignments tried per combination, the best "
                                            "rigid fit first (default: all of them; fewer is faster, and a "
                                            "combination rejected then is not proved unreachable)")
    finger_links: list[String] | None = Field(None, description="the built-in hand's finger faces, by link "
                                              "(default: all of them; with [hand] or robot.hand: hand.fingers)")
    max_iter: PositiveInt = Field(20, description="sequential-SDP iterations per attempt of each reachability BMI")
    restarts: PositiveInt = Field(4, description="attempts of each reachability BMI (new randomization seeds)")
    finger_clearance: NonNegative | None = Field(None, description="each finger's joint frames at least this far "
                                                 "outside its contact's tangent plane (m; default: no such bound)")
    order: PipelineOrder = Field("rank", description="the combinations tried: \"rank\", the certified search's "
                                 "best first; \"random\", random feasible ones the hand's reach test passes (a "
                                 "baseline of what the certified ranking buys), drawn with seed")
    seed: NonNegativeInt = Field(0, description="the random order's and the fallback's seed")
    fallback: NonNegativeInt = Field(0, description="when none of the ranked top combinations is reachable, this "
                                     "many random feasible ones the hand's reach test passes, tried lowest rho first "
                                     "(the result says fallback: the optimum's certificate does not cover them; 0: "
                                     "none)")
    min_grip: Share = Field(0.05, description="a position-controlled hand holds by squeezing: a combination whose "
                            "contacts admit no internal force (G f = 0, in the friction pyramids, every normal force "
                            "at most rho) pressing every contact with at least this share of rho is skipped before "
                            "the hand is asked (rexfs.robots.squeeze.grip_share; 0: none skipped)")
    hold: Boolean = Field(True, description="with collision avoidance on, reject a posture whose joints' springs "
                          "(the hand's stiffness model, rexfs.robots.squeeze) hold W_R from no grip force -- some "
                          "vertex would leave a friction pyramid -- and try the next combination (false: keep it, "
                          "squeezed by the internal force alone; a singular model rejects nothing)")


class FingerSection(Section):
    """One fingertip: its ``link`` and, for ``fingertips = "collision"``, which collision element
    (default 0) and, for a box, the ``normal`` of the touching face; for ``"points"`` a ``point``
    and outward ``normal`` (link frame, m)."""

    link: String = Field(description="the fingertip's link in the URDF")
    collision: NonNegativeInt | None = Field(None, description="fingertips = \"collision\": which collision "
                                             "element of the link (default 0)")
    point: vector(3) | None = Field(None, description="fingertips = \"points\": the contact point (m, link "
                                    "frame)")
    normal: vector(3) | None = Field(None, description="the outward normal (link frame): of the point, or of the "
                                     "touching face of a box collision")


class HandSection(Section):
    """The fingertips of a robot from a model or a URDF (rexfs.robots.fingertips); default: the hand
    model's fingers, their collision geometry."""

    fingertips: FingertipMode = Field("collision", description="the fingertips' geometry: \"collision\" (each "
                                      "finger link's collision sphere or box face) or \"points\" (a point and "
                                      "normal on each link)")
    fingers: list[FingerSection] | None = Field(None, description="the fingertips, one per finger (default: the "
                                                "hand model's)")


class SceneSection(Section):
    """What the object stands on and what else is there (rexfs.collision.scene): a table, the object's
    resting pose on it, obstacles."""

    table_height: Number | None = Field(None, description="the table top's height along table_normal (m, robot "
                                        "base frame); no table when left out")
    table_normal: vector(3) = Field([0.0, 0.0, 1.0], description="the table's upward normal (robot base frame)")
    stable_pose: NonNegativeInt | None = Field(None, description="which resting pose of the object on the table: "
                                               "an index into trimesh's compute_stable_poses, most probable first "
                                               "(default: none, the object stays where pipeline.object_position and "
                                               "object_rpy put it)")
    yaw: Number = Field(0.0, description="the resting object turned about the table normal (degrees)")
    obstacles: list[ObstacleSection] = Field([], description="convex obstacles the robot must clear")
    task_frame: TaskFrame = Field("object", description="the frame of the [task] wrenches: \"object\" (the object "
                                  "frame, as for a search) or \"world\" (the robot base frame, e.g. gravity along -z "
                                  "whatever the object's resting pose; forces and moments are turned into the object "
                                  "frame by its placement, moments stay about the task's origin in the object frame)")


class CollisionSection(Section):
    """Collision avoidance (rexfs.collision): on by default for every robot; ``enabled = false`` turns it
    off, and the result then says so."""

    enabled: Boolean = Field(True, description="keep every link out of the object, the table, the obstacles and "
                             "the robot itself")
    clearance: NonNegative = Field(0.001, description="every link's least distance to the object's convex pieces, "
                                   "the table and the obstacles (m)")
    tip_depth: NonNegative = Field(0.002, description="how far a fingertip (the tip link's own collision "
                                   "elements; the distal phalanx keeps the clearance) may press into the object's "
                                   "pieces at its contact (m)")
    tip_body: Boolean = Field(False, description="let the fingertip's whole rigid body (the distal phalanx the "
                              "tip is fixed to) press tip_depth into the pieces, as rexfs did before 2026-12-25: "
                              "more grasps found, the distal phalanges up to tip_depth inside the pieces")
    concavity: Positive = Field(0.05, description="CoACD's concavity threshold for the object's convex pieces "
                                "(relative to its bounding box; smaller: more pieces, a tighter cover)")
    self_collision: Boolean = Field(True, description="also keep the links apart from each other (adjacent links "
                                    "and the URDF's zero-posture overlaps excluded)")
    hand_search: HandSearch = Field("floating", description="where the hand's postures come from: \"floating\", "
                                    "the hand alone with a free palm started outside the object (rexfs.robots.floating), "
                                    "or \"bmi\", the hand BMI's posture repaired")
    hand_starts: PositiveInt = Field(2, description="palm poses outside the object that the floating hand's "
                                     "collision-free posture search starts from, per finger assignment "
                                     "(rexfs.robots.floating)")


class GraspConfig(SearchSections):
    """A grasp config file (``job = "grasp"``): a search config plus the robot and the pipeline."""

    name: String | None = Field(None, description="the run's name (default: the config file's stem)")
    job: GraspJobKind = Field(description="what the config runs: the grasp pipeline (search, polish, "
                              "reachability)")
    robot: RobotSection = table("the arm and its hand (default: the built-in IRB140 + 3-finger hand)")
    hand: HandSection | None = Field(None, description="the fingertips of a hand model or a URDF "
                                     "(rexfs.robots.fingertips)")
    pipeline: PipelineSection = table("where the object is for the robot, and how reachability is tried")
    scene: SceneSection = table("what the object stands on and what else is there")
    collision: CollisionSection = table("collision avoidance (on by default)")


@dataclass(frozen=True)
class GraspJob:
    """A validated ``job = "grasp"`` config: the search config and problem (candidates filtered),
    the robot, the object pose ``(position, rotation)``, ``top`` K, palm half-spaces ``(k, 4)``,
    hand attempts per assignment, the finger faces, the BMI options and the rest of ``[pipeline]``
    (the order of the tries, its seed, the fallback, the squeeze test's ``min_grip`` and ``hold``)."""

    cfg: RunConfig
    problem: object
    chain: object
    palm: str
    urdf: Path
    position: np.ndarray
    rotation: np.ndarray
    top: int
    halfspaces: np.ndarray
    attempts: int
    faces: tuple
    ik_options: dict
    scene: SceneSection = None
    collision: CollisionSection = None
    base_dir: Path = Path(".")
    order: str = "rank"
    seed: int = 0
    fallback: int = 0
    min_grip: float = 0.05
    hold: bool = True


@dataclass(frozen=True)
class GraspSpec:
    """A parsed grasp config: the :class:`GraspJob` (search problem sampled and robot loaded once)
    and the document (echoed into ``result.json``)."""

    name: str
    source: str
    document: dict
    job: GraspJob


def _rpy_deg(rpy):
    from ..spatial import rpy_matrix

    return rpy_matrix(*np.radians(np.asarray(rpy, float)))


def _fingertips(m, path, problems: Problems):
    """The fingertips of ``[hand]`` (default: the hand model's fingers) on the URDF at ``path``."""
    from ..robots.fingertips import fingertips
    from ..robots.models import MODELS

    hand = m.hand or HandSection()
    fingers = ([f.model_dump(exclude_none=True) for f in hand.fingers] if hand.fingers is not None else
               [dict(f) for f in MODELS[m.robot.hand].fingertips] if m.robot.hand is not None else None)
    if fingers is None:
        problems.add("hand.fingers", "name the fingertip links (the robot has no hand model)")
        return None
    try:
        return fingertips(path, fingers, hand.fingertips)
    except InputError as e:
        problems.add("hand.fingers", e.detail)
        return None


def _faces(links, chain, path, problems: Problems):
    """The finger faces named by ``links`` (None: the built-in hand's), each on a link of ``chain``."""
    from ..robots.models import builtin_faces

    faces = builtin_faces()
    if links is not None:
        by = {f.link: f for f in faces}
        bad = [v for v in links if v not in by]
        if bad:
            problems.add("pipeline.finger_links", f"no contact face known for {bad} (faces: {', '.join(by)})")
            return None
        faces = tuple(by[v] for v in links)
    missing = [f.link for f in faces if chain is not None and f.link not in chain.links]
    if missing:
        problems.add("pipeline.finger_links", f"link {missing[0]!r} is not in {path}")
        return None
    return faces


def parse_grasp(doc: dict, source: str, base_dir: Path | None = None, name: str | None = None) -> GraspJob:
    """A validated :class:`GraspJob`; relative paths against ``base_dir`` (default: the folder of
    ``source``); ``name``: the default name (else the stem of ``source``). One InputError lists every problem."""
    m = validate(GraspConfig, doc, source)
    base_dir = Path(source).parent if base_dir is None else Path(base_dir)
    name = m.name if m.name is not None else default_name(source, name)
    problems = Problems(source)
    nominal = build_problem(m, doc, source, base_dir, name, problems)
    problem = whole = robust_problem(m, nominal, problems)
    if problem is not None and (problem.dim != 3 or not problem.contact.polishable):
        problems.add("grasp", "the grasp pipeline needs a 3D object and point contacts")
    chain, palm, path = problems.attempt(load_robot, m.robot, source, base_dir) or (None, None, None)
    p = m.pipeline
    if m.hand is not None or m.robot.hand is not None:
        if p.finger_links is not None:
            problems.add("pipeline.finger_links", "the built-in hand's faces; with [hand] or robot.hand name "
                         "the fingers in hand.fingers")
        faces = _fingertips(m, path, problems) if path is not None else None
    else:
        faces = _faces(p.finger_links, chain, path, problems)
    below = [f.link for f in faces or () if chain is not None and palm not in {j.parent for j in chain.path_to(f.link)}]
    if below:
        problems.add("hand.fingers" if m.hand is not None or m.robot.hand is not None else "pipeline.finger_links",
                     f"{below[0]!r} does not hang below the palm link {palm!r}")
        faces = None
    if faces is not None and len(faces) != m.grasp.fingers:
        problems.add("grasp.fingers", f"{len(faces)} finger faces but grasp.fingers = {m.grasp.fingers}")
    if problem is not None and p.candidate_labels is not None:
        from ..problem.candidates import Candidates

        c = problem.candidates
        keep = np.isin(c.labels, p.candidate_labels) if c.labels is not None else np.zeros(c.n, bool)
        if keep.sum() < problem.fingers:
            problems.add("pipeline.candidate_labels", f"keeps {int(keep.sum())} candidates, fewer than the fingers")
        else:
            problem = replace(problem, candidates=Candidates(c.points[keep], c.normals[keep], c.mu[keep],
                                                             c.labels[keep], source=c.source, orientation="outward"))
    from ..search.methods import choices

    if not choices()[m.search.method].ranking:
        problems.add("search.method", f"the grasp pipeline tries the top K combinations: it needs a method that "
                     f"ranks ({', '.join(k for k, v in choices().items() if v.ranking)}), not {m.search.method!r}")
    if m.scene.stable_pose is not None and m.scene.table_height is None:
        problems.add("scene.stable_pose", "a stable pose rests the object on a table: give scene.table_height")
    if m.scene.stable_pose is not None and p.object_rpy is not None:
        problems.add("pipeline.object_rpy", "the object rests on the table in scene.stable_pose: turn it with "
                     "scene.yaw instead")
    if m.scene.stable_pose is not None and problem is not None and not hasattr(problem.geometry, "to_trimesh"):
        problems.add("scene.stable_pose", "a stable pose needs an object with a mesh or a primitive shape")
    problems.report()
    search_doc = {k: v for k, v in doc.items() if k not in ("job", "robot", "hand", "pipeline")}
    cfg = run_config(m, name, "search", nominal, whole, search_doc)
    K = p.top if p.top is not None else (cfg.top if "top" in m.search.model_fields_set else 10)
    position = np.zeros(3) if p.object_position is None else np.array(p.object_position, dtype=float)
    rpy = np.zeros(3) if p.object_rpy is None else np.array(p.object_rpy, dtype=float)
    hs = np.zeros((0, 4)) if p.palm_halfspaces is None else np.array(p.palm_halfspaces, dtype=float)
    return GraspJob(cfg, problem, chain, palm, path, position, _rpy_deg(rpy), K, hs, p.hand_attempts, faces,
                    {"max_iter": p.max_iter, "restarts": p.restarts, "clearance": p.finger_clearance,
                     "max_assignments": p.assignments},
                    m.scene, m.collision, base_dir, p.order, p.seed, p.fallback, p.min_grip, p.hold)


def parse(doc: dict, source: str, base_dir: Path, *, name: str | None = None) -> GraspSpec:
    """The :class:`GraspSpec` of a grasp config (``name``: the default name, else the stem of ``source``)."""
    return GraspSpec(doc.get("name", default_name(source, name)), source, doc,
                     parse_grasp(doc, source, base_dir, name=name))
