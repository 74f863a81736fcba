"""``rexfs export DIR``: a robot grasp folder in a form other tools read.

* ``--format json`` (``grasp.export.json``): a neutral, documented record (:data:`JSON_FORMAT`): the
  object (mesh path, scale, pose), the palm (link, position, quaternion ``w, x, y, z``, world = the
  robot's base frame, m), the grasp's joint angles by URDF name, the pregrasp / grasp / squeeze
  postures (:mod:`.squeeze`), the contacts (world points, outward normals, the finger link of each,
  the squeeze's grip force), rho (N) and a digest of ``result.json`` (the certificate it carries).
* ``--format dexgraspbench`` (``grasp.dexgraspbench.npy``): the benchmark's per-grasp dictionary --
  ``obj_path``, ``obj_scale``, ``obj_pose`` (position, quaternion ``w`` first), ``pregrasp_qpos``,
  ``grasp_qpos``, ``squeeze_qpos`` -- in the floating-hand convention of the MuJoCo Menagerie Allegro
  model: the palm's position and quaternion (``w`` first), then its 16 joints ``ffj0-3, mfj0-3,
  rfj0-3, thj0-3``. The Menagerie palm body is the URDF's ``palm_link`` frame (its fingers' bases sit
  at the URDF's joint origins), and ``joint_{4f + k}.0`` is finger ``f``'s joint ``k``
  (:data:`MENAGERIE_ALLEGRO`); ``scripts/check_menagerie_allegro.py`` measures the fingertips of both
  models at random joint angles (the Menagerie file is not in this repository). Saved by
  ``numpy.save`` of a dict: load with ``np.load(path, allow_pickle=True).item()``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import write_text_atomic
from ..problem.run_folder import RESULT, RunFolder
from ..spatial import quat_from_matrix

__all__ = ["FORMATS", "JSON_FORMAT", "MENAGERIE_ALLEGRO", "export_dir"]

FORMATS = ("json", "dexgraspbench")
JSON_FORMAT = "rexfs-grasp-export/1"
MENAGERIE_ALLEGRO = {f"joint_{4 * f + k}.0": f"{finger}j{k}" for f, finger in enumerate(("ff", "mf", "rf", "th"))
                     for k in range(4)}  # URDF joint -> Menagerie joint, in the Menagerie's qpos order


def _pose(R, p) -> list:
    return [float(v) for v in np.asarray(p, float)] + [float(v) for v in quat_from_matrix(np.asarray(R, float))]


def _load(run: RunFolder) -> tuple[dict, dict]:
    result = run.result  # strict: a key twice, NaN, nested too deep ... an InputError naming it
    chosen = result.get("chosen")
    if "palm_link" not in result or not isinstance(chosen, dict):
        raise InputError("not a robot grasp folder with a chosen grasp", source=run.where, field="chosen")
    if not isinstance(chosen.get("postures"), dict):
        raise InputError("no postures (a grasp run with collision avoidance on writes them)",
                         source=run.where, field="chosen.postures")
    return result, chosen


def _object(run: RunFolder) -> dict:
    """The object's mesh (its path resolved against the config echo's folder), scale and pose (world)."""
    echo = run.table("config")
    obj = (echo.get("document") or {}).get("object") or {}
    where = Path(echo.get("path", ".")).parent
    mesh = obj.get("file")
    path = None if mesh is None else str((where / mesh).resolve()) if not Path(mesh).is_absolute() else mesh
    R, p = run.object_pose() if "object_pose" in run.result else (np.eye(3), np.zeros(3))
    return {"mesh": path, "scale": float(obj.get("scale", 1.0)), "pose": _pose(R, p)}


def _qpos(chosen: dict, angles: dict | None) -> np.ndarray | None:
    if angles is None:
        return None
    palm = _pose(chosen["palm_rotation"], chosen["palm_position"])
    return np.array(palm + [float(angles[n]) for n in MENAGERIE_ALLEGRO])


def export_dir(folder, fmt: str, out=None) -> Path:
    """Write ``folder``'s chosen grasp in format ``fmt`` (module docstring) to ``out`` (default: into
    the folder); returns the path written."""
    run = RunFolder(folder)
    folder = run.path
    if fmt not in FORMATS:
        raise InputError(f"unknown format {fmt!r} (formats: {', '.join(FORMATS)})", field="--format")
    result, chosen = _load(run)
    postures, obj = chosen["postures"], _object(run)
    if fmt == "dexgraspbench":
        missing = [n for n in MENAGERIE_ALLEGRO if n not in chosen["joint_angles"]]
        if missing:
            raise InputError("the dexgraspbench format maps the Allegro hand's joints (joint_0.0 ... joint_15.0); "
                             f"this robot has no {missing[0]}", source=run.where,
                             field="chosen.joint_angles")
        record = {"obj_path": obj["mesh"], "obj_scale": obj["scale"], "obj_pose": np.array(obj["pose"]),
                  "pregrasp_qpos": _qpos(chosen, postures.get("pregrasp")),
                  "grasp_qpos": _qpos(chosen, postures["grasp"]), "squeeze_qpos": _qpos(chosen, postures["squeeze"])}
        if record["pregrasp_qpos"] is None:  # no collision-free pregrasp: the grasp itself
            record["pregrasp_qpos"] = record["grasp_qpos"].copy()
        path = Path(out) if out else folder / "grasp.dexgraspbench.npy"
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".part.npy")
        np.save(tmp, record, allow_pickle=True)
        tmp.replace(path)
        return path
    grip = (postures.get("grip") or {}).get("forces")
    contacts = [{"point": x, "normal": n, "finger_link": link, "grip_force": None if grip is None else grip[k]}
                for k, (x, n, link) in enumerate(zip(chosen["contact_points"], chosen["contact_normals"],
                                                      chosen["finger_faces"]))]
    digest = hashlib.sha256((folder / RESULT).read_bytes()).hexdigest()
    record = {"format": JSON_FORMAT, "units": {"length": "m", "angle": "rad", "force": "N"},
              "frame": "the robot's base frame (world); quaternions w, x, y, z",
              "object": obj, "robot": {"urdf": result.get("urdf"), "palm_link": result["palm_link"]},
              "palm": {"position": _pose(chosen["palm_rotation"], chosen["palm_position"])[:3],
                       "quaternion": _pose(chosen["palm_rotation"], chosen["palm_position"])[3:]},
              "joint_angles": chosen["joint_angles"],
              "postures": {k: postures.get(k) for k in ("pregrasp", "grasp", "squeeze")},
              "stiffness": postures.get("stiffness"), "contacts": contacts, "rho": chosen.get("rho"),
              "result_sha256": digest,
              "certificate": {"planes": len((chosen.get("collision") or {}).get("planes") or []),
                              "verify": f"rexfs verify {folder}"}}
    path = Path(out) if out else folder / "grasp.export.json"
    write_text_atomic(path, json.dumps(record, indent=2) + "\n")
    return path
