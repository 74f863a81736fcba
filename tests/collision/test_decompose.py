"""The object's convex pieces cover it (the planes' proof rests on that), come back from the cache
unchanged, and a convex mesh is its own single piece; the checkout's own meshes come with their
pieces (data/pieces), which cover them."""

import numpy as np
import pytest
import trimesh

from rexfs.collision.decompose import convex_pieces
from rexfs.data import ycb_meshes
from rexfs.geometry import build_object


def _inside_some(points, pieces, tol=1e-6) -> np.ndarray:
    inside = np.zeros(len(points), bool)
    for V in pieces:
        hull = trimesh.convex.convex_hull(V)
        A = hull.face_normals
        b = (A * hull.triangles[:, 0]).sum(1)
        inside |= ((points @ A.T - b) <= tol).all(axis=1)
    return inside


def _l_shape():
    return trimesh.boolean.union([trimesh.creation.box([0.1, 0.02, 0.02]),
                                  trimesh.creation.box([0.02, 0.1, 0.02], trimesh.transformations.translation_matrix(
                                      [0.04, 0.04, 0]))], engine="manifold")


def test_a_convex_mesh_is_one_piece_without_coacd(tmp_path, monkeypatch):
    monkeypatch.setenv("REXFS_CACHE", str(tmp_path))
    box = trimesh.creation.box([0.1, 0.2, 0.3])
    (piece,) = convex_pieces(box)
    assert len(piece) == 8 and not (tmp_path / "pieces").exists()


def test_a_concave_mesh_is_covered_by_its_pieces_and_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("REXFS_CACHE", str(tmp_path))
    L = _l_shape()
    pieces = convex_pieces(L)
    assert len(pieces) >= 2
    hull_only = _inside_some(np.array([[0.0, 0.03, 0.0]]), [L.convex_hull.vertices])
    assert hull_only.all() and not _inside_some(np.array([[0.0, 0.03, 0.0]]), pieces).any()  # the notch is free
    pts = np.vstack([L.vertices, trimesh.sample.volume_mesh(L, 2000)])
    assert _inside_some(pts, pieces, tol=1e-5).all()
    assert len(list((tmp_path / "pieces").glob("*.npz"))) == 1
    again = convex_pieces(L)
    assert len(again) == len(pieces) and all(np.array_equal(a, b) for a, b in zip(again, pieces))


@pytest.mark.parametrize("name", ["banana", "gelatin_box", "master_chef_can", "mustard_bottle", "power_drill"])
def test_the_bundled_pieces_cover_each_real_scan_without_coacd(name, tmp_path, monkeypatch):
    """data/pieces (scripts/bundle_pieces.py) holds the pieces of each YCB mesh as a config loads it:
    they come back with CoACD unavailable and an empty cache, and cover the real scan."""
    import coacd

    monkeypatch.setenv("REXFS_CACHE", str(tmp_path))
    monkeypatch.setattr(coacd, "run_coacd", lambda *a, **k: pytest.fail("CoACD ran: no bundled pieces"))
    mesh = build_object({"type": "mesh", "file": str(ycb_meshes() / f"{name}.obj")}, base_dir=".",
                        source="test").to_trimesh()
    pieces = convex_pieces(mesh)
    assert 1 <= len(pieces) <= 40 and not (tmp_path / "pieces").exists()
    pts = np.vstack([mesh.vertices, trimesh.sample.volume_mesh(mesh, 3000)])
    inside = _inside_some(pts, pieces, tol=1e-4)
    assert inside.all(), f"{(~inside).sum()} of {len(pts)} points outside every piece"


def test_a_damaged_bundled_file_is_passed_over(tmp_path, monkeypatch):
    from rexfs.collision import decompose

    monkeypatch.setenv("REXFS_CACHE", str(tmp_path))
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"not a zip")
    monkeypatch.setattr(decompose, "bundled_path", lambda digest, threshold: broken)
    pieces = convex_pieces(_l_shape())  # CoACD afresh, into the user cache
    assert len(pieces) >= 2 and len(list((tmp_path / "pieces").glob("*.npz"))) == 1
