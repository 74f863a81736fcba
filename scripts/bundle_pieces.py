"""The convex pieces of the repository's own meshes, written to ``data/pieces`` (rexfs.collision.decompose).

    python scripts/bundle_pieces.py            # the five YCB meshes of data/ycb, at the default concavity
    python scripts/bundle_pieces.py --check    # exit 1 unless every bundled file matches a fresh CoACD run

Each mesh is loaded as a config's ``[object] type = "mesh"`` loads it (the same vertex and face arrays,
so the same content digest), decomposed by CoACD at :data:`~rexfs.collision.decompose.THRESHOLD`
(seed 0), and saved under its content and threshold. ``rexfs`` then reads these before any cache:
the bundled configs and the tests get the same pieces on every machine, and a fresh clone skips
CoACD's ~10-40 s per mesh. Run it again when a mesh of data/ycb or the loading of meshes changes.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from _outputs import fail

from rexfs import data
from rexfs.collision.decompose import (THRESHOLD, _coacd, bundled_path, convex_pieces, is_convex, mesh_digest,
                                      save_pieces)
from rexfs.errors import InputError
from rexfs.geometry import build_object

SCRIPT = "bundle_pieces.py"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare the bundled files with a fresh CoACD run")
    args = ap.parse_args(argv)
    try:
        folder = data.ycb_meshes()
    except InputError as e:
        fail(SCRIPT, str(e), 2)
    bad = []
    for path in sorted(folder.glob("*.obj")):
        mesh = build_object({"type": "mesh", "file": str(path)}, base_dir=folder, source=SCRIPT).to_trimesh()
        V, F = np.asarray(mesh.vertices, float), np.asarray(mesh.faces)
        if is_convex(mesh, mesh.convex_hull):
            print(f"{path.name}: convex, its own hull (no CoACD, nothing to bundle)", file=sys.stderr)
            continue
        target = bundled_path(mesh_digest(V, F), THRESHOLD)
        # writing: what rexfs computes (the cache's, when this CoACD filled it); checking: CoACD afresh
        pieces = _coacd(V, F, THRESHOLD) if args.check else convex_pieces(mesh, THRESHOLD)
        if args.check:
            with np.load(target) as z:
                same = int(z["count"]) == len(pieces) and all(
                    np.allclose(z[f"piece{i}"], p) for i, p in enumerate(pieces))
            bad += [] if same else [path.name]
            print(f"{path.name}: {'same' if same else 'DIFFERENT'} ({len(pieces)} pieces)", file=sys.stderr)
        else:
            save_pieces(target, pieces)
            print(f"{path.name}: {len(pieces)} pieces -> {target.relative_to(folder.parents[1])}", file=sys.stderr)
    if bad:
        fail(SCRIPT, f"the bundled pieces differ from CoACD's for {', '.join(bad)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
