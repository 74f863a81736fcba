"""Where the data shared beside the repository lives (the YCB meshes of the tests and benchmarks).

The meshes are not part of the repository: they sit in a ``shared`` folder next to it. One function
finds that folder for the scripts and the tests alike, wherever the clone is.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import InputError

__all__ = ["SHARED_ENV", "shared_dir", "shared_meshes"]

SHARED_ENV = "REXFS_SHARED"
_FALLBACK = Path("/work/shared")


def _candidates() -> list[Path]:
    """Where to look, in order: ``$REXFS_SHARED``; ``shared/`` next to the source checkout this
    package was imported from (a folder with ``pyproject.toml``) and next to the current directory;
    ``/work/shared``."""
    out = []
    if os.environ.get(SHARED_ENV):
        out.append(Path(os.environ[SHARED_ENV]).expanduser())
    checkout = Path(__file__).resolve().parents[1]
    for root in ([checkout] if (checkout / "pyproject.toml").is_file() else []) + [Path.cwd()]:
        out.append(root.parent / "shared")
    out.append(_FALLBACK)
    return list(dict.fromkeys(p.absolute() for p in out))


def shared_dir(sub: str = "") -> Path:
    """The first shared folder that has ``sub`` (a relative path, e.g. ``"meshes/ycb"``); raises
    :class:`~rexfs.errors.InputError` naming every place looked at (set ``$REXFS_SHARED`` to the
    folder that holds ``sub``) when none has it."""
    tried = _candidates()
    for base in tried:
        if (base / sub).is_dir():
            return base / sub
    where = ", ".join(str(p / sub) for p in tried)
    raise InputError(f"no shared data folder {sub or '.'!r} found (looked at {where}); "
                     f"set {SHARED_ENV} to the folder that holds it", source="shared data")


def shared_meshes() -> Path:
    """The folder of the five YCB meshes (``.../shared/meshes/ycb``)."""
    return shared_dir("meshes/ycb")
