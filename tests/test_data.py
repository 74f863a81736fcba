"""rexfs.data: the shared meshes are found from $REXFS_SHARED or next to the checkout, and a missing
folder is one clear error that names every place looked at."""

from __future__ import annotations

import pytest

from rexfs import data
from rexfs.errors import InputError


def test_shared_meshes_found_next_to_the_checkout_or_by_env(tmp_path, monkeypatch):
    monkeypatch.delenv(data.SHARED_ENV, raising=False)
    ycb = data.shared_meshes()
    assert (ycb / "mustard_bottle.obj").is_file() and ycb.parts[-2:] == ("meshes", "ycb")
    (tmp_path / "meshes" / "ycb").mkdir(parents=True)
    monkeypatch.setenv(data.SHARED_ENV, str(tmp_path))
    assert data.shared_meshes() == tmp_path / "meshes" / "ycb"  # the environment comes first


def test_missing_shared_folder_names_where_it_looked(tmp_path, monkeypatch):
    monkeypatch.setenv(data.SHARED_ENV, str(tmp_path))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(data, "_FALLBACK", tmp_path / "nowhere")
    monkeypatch.setattr(data, "__file__", str(tmp_path / "pkg" / "rexfs" / "data.py"))  # not a checkout
    with pytest.raises(InputError) as e:
        data.shared_dir("meshes/ycb")
    msg = str(e.value)
    assert str(tmp_path / "meshes/ycb") in msg and str(tmp_path / "nowhere" / "meshes/ycb") in msg
    assert data.SHARED_ENV in msg and msg.startswith("shared data: ")
