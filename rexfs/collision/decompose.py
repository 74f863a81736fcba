"""An object as convex pieces: the convex hulls of a partition of its mesh (CoACD, Wei et al.,
"Approximate Convex Decomposition for 3D Meshes with Collision-Aware Concavity and Tree Search",
SIGGRAPH 2022; the ``coacd`` package), cached by the mesh's content.

Why pieces: a plane that separates a link from every piece separates it from the object, *if the
pieces cover the object*. The hull of each part of a partition holds that part, so the union of the
hulls holds the whole solid; CoACD's pieces are such hulls (of the parts its cuts leave). They bulge
out of the real surface by at most about the concavity ``threshold`` (relative to the mesh's
bounding box; 0.05, CoACD's default, measured 3.3 mm on the YCB mustard bottle, 4.3 mm on the
drill): the certificate is conservative by that much, never unsound. A convex mesh (its volume
within ``CONVEX_TOL`` of its hull's) is one piece, its hull, without CoACD.

The cache lives in ``$REXFS_CACHE/pieces`` (default ``~/.cache/rexfs``), one ``.npz`` per mesh
content, threshold and CoACD version; a damaged file is recomputed. The checkout carries the pieces of
its own meshes (``data/pieces``, one ``.npz`` per mesh content and threshold, written by
``scripts/bundle_pieces.py``): they come first, so the bundled configs and the tests give the same
pieces on every machine whatever CoACD version is installed, and a fresh clone does not spend the
~10-40 s per mesh that CoACD takes.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from .shapes import hull_vertices

__all__ = ["THRESHOLD", "CONVEX_TOL", "convex_pieces", "mesh_digest", "is_convex", "bundled_path", "save_pieces"]

THRESHOLD = 0.05   # CoACD's concavity threshold (its default)
CONVEX_TOL = 1e-3  # relative volume gap under which a mesh is its own single convex piece
SEED = 0           # CoACD's random seed: the same pieces on every machine


def _cache_dir() -> Path:
    return Path(os.environ.get("REXFS_CACHE") or Path.home() / ".cache" / "rexfs") / "pieces"


def mesh_digest(vertices, faces) -> str:
    """SHA-256 of a mesh's vertex (float64) and face (int64) arrays."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def _coacd(vertices, faces, threshold: float) -> list[np.ndarray]:
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(vertices, float), np.asarray(faces, np.int64)),
                            threshold=threshold, seed=SEED)
    return [hull_vertices(v) for v, _ in parts if len(v) >= 4]


def convex_pieces(mesh, threshold: float = THRESHOLD) -> tuple[np.ndarray, ...]:
    """The vertices ``(k_i, 3)`` of each convex piece of the trimesh ``mesh`` (its own frame, m)."""
    import trimesh

    V, F = np.asarray(mesh.vertices, float), np.asarray(mesh.faces)
    hull = trimesh.Trimesh(V, F, process=False).convex_hull
    if is_convex(mesh, hull):
        return (np.asarray(hull.vertices, float),)
    digest = mesh_digest(V, F)
    bundled = _load(bundled_path(digest, threshold))  # before CoACD is even imported
    if bundled is not None:
        return bundled
    import coacd

    version = getattr(coacd, "__version__", "") or _dist_version("coacd")
    key = hashlib.sha256(f"{digest}|{threshold!r}|{version}".encode()).hexdigest()[:24]
    path = _cache_dir() / f"{key}.npz"
    cached = _load(path)
    if cached is not None:
        return cached
    pieces = _coacd(V, F, threshold) or [np.asarray(hull.vertices, float)]
    save_pieces(path, pieces)
    return tuple(pieces)


def is_convex(mesh, hull) -> bool:
    """Whether the watertight trimesh ``mesh`` fills its convex ``hull`` within :data:`CONVEX_TOL`."""
    volume = abs(mesh.volume) if mesh.is_watertight else 0.0
    return volume > 0 and hull.volume - volume <= CONVEX_TOL * hull.volume


def _load(path) -> tuple | None:
    """The pieces saved at ``path`` (:func:`save_pieces`); None when absent or damaged."""
    try:
        with np.load(path) as z:
            return tuple(z[f"piece{i}"] for i in range(int(z["count"])))
    except (OSError, KeyError, ValueError, TypeError):
        return None


def bundled_path(digest: str, threshold: float) -> Path | None:
    """Where the checkout keeps the pieces of the mesh with content ``digest`` (``data/pieces``;
    None outside a checkout)."""
    from ..data import data_dir
    from ..errors import InputError

    try:
        folder = data_dir("pieces")
    except InputError:
        return None
    return folder / f"{hashlib.sha256(f'{digest}|{threshold!r}'.encode()).hexdigest()[:24]}.npz"


def save_pieces(path: Path, pieces) -> None:
    """``pieces`` written to ``path`` atomically (a ``.npz``: ``count`` and ``piece0``, ...)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
    np.savez(tmp, count=len(pieces), **{f"piece{i}": p for i, p in enumerate(pieces)})
    os.replace(tmp, path)


def _dist_version(name: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return ""
