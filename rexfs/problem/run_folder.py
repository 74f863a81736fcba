"""A result folder as every tool reads it back: ``rexfs verify``, ``simulate``, ``rexfs.forces``,
``export`` and ``report`` all go through :class:`RunFolder`.

* ``result.json``, read once by the tools' one strict reader (:func:`rexfs.io.read_json`: a key twice,
  NaN, nested too deep ... is an InputError naming the file);
* a search run's resolved problem, ``config.toml`` + ``candidates.csv`` (:mod:`.resolved`), rebuilt
  and required to have the digest ``result.json`` names (:meth:`RunFolder.search_config`): a
  certificate of another problem is refused, never used;
* a robot (``grasp``) run's placement: the object frame in the world (``x_world = R x + t``), the
  config echo's job rebuilt and placed as the pipeline placed it -- on its table in a stable pose, or
  where ``[pipeline]`` puts it (:func:`rexfs.robots.clearance.place_object`) -- and its W_R turned into
  the object frame when ``[scene] task_frame = "world"``
  (:func:`rexfs.robots.clearance.task_in_object_frame`), the recorded pose required to be that one
  (:meth:`RunFolder.placement`); world points and normals taken back to the object frame by one
  function (:func:`to_object_frame`).

Every refusal is an :class:`~rexfs.errors.InputError` of one line naming the file and the field (the
CLI's exit 2). The config parsing and the robot placement are imported where they are used: this
module sits with the problem it rebuilds, and the parsers and the placement sit above it.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from ..errors import InputError
from .resolved import CANDIDATES, CONFIG, problem_digest

__all__ = ["RESULT", "RunFolder", "Placement", "to_object_frame"]

RESULT = "result.json"
RESOLVED = f"the run's resolved problem ({CONFIG} + {CANDIDATES})"
ECHOED = "the problem its config echo rebuilds"
POSE_MATCH = 1e-12  # relative agreement of the recorded object pose with the rebuilt one


def to_object_frame(R, t, points=None, normals=None) -> tuple:
    """World ``points`` (m, 3) and ``normals`` (m, 3) of an object placed at ``x_world = R x + t`` in its
    own frame: ``R'(p - t)`` and ``R'n``, row-wise (None stays None)."""
    R, t = np.asarray(R, float), np.asarray(t, float)
    return (None if points is None else (np.asarray(points, float) - t) @ R,
            None if normals is None else np.asarray(normals, float) @ R)


class Placement(SimpleNamespace):
    """A robot run's object placement rebuilt from its config: ``job`` (the
    :class:`~rexfs.config.grasp.GraspJob`), ``rotation`` and ``position`` (``x_world = R x + t``) and
    ``problem`` (the job's problem, its W_R in the object frame: as the search saw it)."""


def _matches(value, rebuilt: np.ndarray, tol: float) -> bool:
    try:
        stored = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return stored.shape == rebuilt.shape and bool(np.allclose(stored, rebuilt, rtol=tol,
                                                              atol=tol * max(1.0, float(np.abs(rebuilt).max()))))


class RunFolder:
    """The result folder ``path`` (or the folder of the ``result.json`` file ``path``). ``result``: the document
    itself when it is already in memory (a job's record; ``where`` then names it in errors)."""

    def __init__(self, path=None, *, result: dict | None = None, where: str | None = None):
        path = Path(path) if path is not None else None
        self.path = path.parent if path is not None and path.name == RESULT and not path.is_dir() else path
        self.where = where if where is not None else str(self.path / RESULT) if self.path is not None else RESULT
        if result is not None:
            self.__dict__["result"] = result

    # ---- the files ----------------------------------------------------------------------------------

    def has(self, name: str) -> bool:
        """Whether the folder holds the file ``name``."""
        return self.path is not None and (self.path / name).is_file()

    def read_json(self, name: str, source: str | None = None):
        """The JSON document of the folder's file ``name``, by the strict reader (``source``: how errors
        name it; default its path)."""
        from ..io import read_json

        return read_json(self.path / name, source=source)

    @cached_property
    def document(self):
        """``result.json``'s JSON value, whatever it is (strict); an InputError when the folder has none."""
        if not self.has(RESULT):
            raise InputError(f"not a result folder (no {RESULT})", source=str(self.path))
        return self.read_json(RESULT)

    @cached_property
    def result(self) -> dict:
        """``result.json`` (:attr:`document`), an InputError unless it is a JSON object."""
        doc = self.document
        if not isinstance(doc, dict):
            raise InputError(f"not a result: a JSON {type(doc).__name__}, not an object", source=self.where)
        return doc

    @property
    def job(self):
        """The job ``result.json`` names (``"search"`` when it names none)."""
        return self.result.get("job", "search")

    def table(self, key: str) -> dict:
        """``result.json``'s ``key`` when it is a JSON object, else ``{}``."""
        value = self.result.get(key)
        return value if isinstance(value, dict) else {}

    # ---- a search run: the resolved problem ---------------------------------------------------------

    def config(self, path=None):
        """The :class:`~rexfs.config.search.RunConfig` of the folder's ``config.toml`` (or of the user's
        own config at ``path``), read once."""
        from ..jobs.force_bound import load_config

        if path is not None:
            return load_config(Path(path))
        if "_config" not in self.__dict__:
            self.__dict__["_config"] = load_config(self.path / CONFIG)
        return self.__dict__["_config"]

    def search_config(self):
        """:meth:`config` of a search run folder whose problem has the digest ``result.json`` names (the
        robust problem under margins); an InputError naming ``problem.digest`` otherwise."""
        if not self.has(CONFIG):
            raise InputError(f"no {CONFIG}: not a search run folder", source=str(self.path))
        cfg = self.config()
        if self.table("problem").get("digest") != problem_digest(cfg.problem):
            raise InputError(f"the run names another problem than its {CONFIG} + {CANDIDATES} rebuild",
                             source=self.where, field="problem.digest")
        return cfg

    def require_contacts_match(self, problem, contacts) -> None:
        """``result.json``'s ``contact_points``, ``contact_normals`` and ``contact_mu`` must be those of
        ``contacts`` in the rebuilt ``problem`` (to :data:`POSE_MATCH`): an edited friction coefficient
        is refused, never used."""
        c, idx = problem.candidates, list(contacts)
        for key, value in (("contact_points", c.points), ("contact_normals", c.normals), ("contact_mu", c.mu)):
            self.require_match(key, value[idx], RESOLVED)

    def require_match(self, field: str, rebuilt, what: str) -> None:
        """The value at the dotted ``field`` of ``result.json`` must equal ``rebuilt`` (the array
        rebuilt from ``what``) to :data:`POSE_MATCH`; else an InputError naming the field."""
        value = self.result
        for key in field.split("."):
            value = value.get(key) if isinstance(value, dict) else None
        if not _matches(value, np.asarray(rebuilt, float), POSE_MATCH):
            raise InputError(f"differs from {what}", source=self.where, field=field)

    # ---- a robot run: the config echo and the placement ---------------------------------------------

    def echo(self) -> tuple[dict, str]:
        """``(document, path)`` of the config echo ``result.json`` records (``config``)."""
        echo = self.table("config")
        if not isinstance(echo.get("document"), dict) or not isinstance(echo.get("path"), str):
            raise InputError("no config echo (path, document) to rebuild the problem from", source=self.where,
                             field="config")
        return echo["document"], echo["path"]

    def chosen(self) -> dict:
        """The grasp a robot run chose (``result.json``'s ``chosen``)."""
        chosen = self.result.get("chosen")
        if not isinstance(chosen, dict):
            raise InputError(f"no grasp chosen (status {self.result.get('status')!r})", source=self.where,
                             field="chosen")
        return chosen

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """``(R, t)``: the object pose ``result.json`` records (``object_pose``), finite, (3, 3) and (3,)."""
        pose = self.table("object_pose")
        out = []
        for key, shape in (("rotation", (3, 3)), ("position", (3,))):
            try:
                a = np.asarray(pose.get(key), dtype=float)
            except (TypeError, ValueError):
                a = None
            if a is None or a.shape != shape or not np.isfinite(a).all():
                raise InputError(f"must be {shape} finite numbers", source=self.where, field=f"object_pose.{key}")
            out.append(a)
        return out[0], out[1]

    def robot_job(self, config=None):
        """The :class:`~rexfs.config.grasp.GraspJob` of the config echo (relative paths against the
        config's folder as recorded), or of the grasp config at ``config`` (a TOML path)."""
        from ..config.grasp import parse_grasp

        if config is not None:
            from ..config.common import read_toml

            return parse_grasp(read_toml(config), str(config))
        document, path = self.echo()
        return parse_grasp(document, path)

    def placement(self, config=None, *, check: bool = True) -> Placement:
        """The object placed as the run placed it (module docstring) for :meth:`robot_job` ``(config)``;
        ``check``: the recorded ``object_pose`` must be that placement (an InputError naming the field)."""
        from ..robots.clearance import place_object

        job = self.robot_job(config)
        R, t, _ = place_object(job)
        if check:
            self.require_match("object_pose.rotation", R, ECHOED)
            self.require_match("object_pose.position", t, ECHOED)
        return Placement(job=job, rotation=R, position=t, problem=task_in_object_frame(job.scene, job.problem, R))

    def echoed_search(self):
        """The :class:`~rexfs.config.search.RunConfig` of the search sections of a robot run's config
        echo (:data:`rexfs.config.search.SECTIONS`: the object, its candidates, W_R, the grasp and its
        margins), without the robot: what a tool that does not load the robot needs."""
        from ..config.search import SECTIONS, parse_config

        document, path = self.echo()
        search = {k: v for k, v in document.items() if k in SECTIONS and k != "job"}
        return parse_config(search, source=path, base_dir=Path(path).parent)

    def echoed_scene(self):
        """The config echo's ``[scene]`` (:class:`~rexfs.config.grasp.SceneSection`, defaults filled in)."""
        from ..config.common import validate
        from ..config.grasp import SceneSection

        document, path = self.echo()
        return validate(SceneSection, document.get("scene") or {}, path)


def task_in_object_frame(scene, problem, R):
    """``problem`` with its W_R in the object frame of rotation ``R`` under the ``[scene]`` ``scene``
    (:func:`rexfs.robots.clearance.task_in_object_frame`, the pipeline's own turn)."""
    from ..robots.clearance import task_in_object_frame as turn

    return turn(SimpleNamespace(scene=scene, problem=problem), R)
