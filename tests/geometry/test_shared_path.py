"""``[object] file = "shared:..."``: a mesh in the shared data folder beside the clone (rexfs.data)."""

import subprocess
import sys

import pytest

from rexfs.data import SHARED_ENV, shared_meshes
from rexfs.errors import InputError
from rexfs.geometry import mesh_path


def test_shared_prefix_names_the_shared_folder_wherever_the_config_is(tmp_path):
    assert mesh_path("shared:meshes/ycb/mustard_bottle.obj", tmp_path, "x.toml") == \
        shared_meshes() / "mustard_bottle.obj"
    assert mesh_path("a/b.obj", tmp_path, "x.toml") == tmp_path / "a" / "b.obj"


def test_a_missing_shared_folder_is_one_line_naming_the_field(tmp_path, monkeypatch):
    monkeypatch.setenv(SHARED_ENV, str(tmp_path))
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError) as e:
        mesh_path("shared:nowhere/x.obj", tmp_path, "x.toml")
    assert e.value.field == "object.file" and "REXFS_SHARED" in str(e.value)
    cfg = tmp_path / "c.toml"
    cfg.write_text('[object]\ntype = "mesh"\nfile = "shared:nowhere/x.obj"\n[task]\ntype = "gravity"\n'
                   'weight = [0, 0, -5]\n[grasp]\nfingers = 3\nmu = 0.5\n')
    r = subprocess.run([sys.executable, "-m", "rexfs", "run", str(cfg), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "object.file" in r.stderr
    assert not (tmp_path / "o").exists()
