"""``job = "reach"`` and ``job = "grasp"`` through the CLI and the experiment runner."""

import json
from pathlib import Path

import numpy as np
import pytest

from rexfs.cli import main
from rexfs.experiments.runner import run_sweep

ROOT = Path(__file__).resolve().parents[2]


def yourdfpy_fk(urdf, angles, link):
    import yourdfpy

    u = yourdfpy.URDF.load(str(urdf), load_meshes=False)
    u.update_cfg(np.array([angles[n] for n in u.actuated_joint_names]))
    return u.get_transform(link, u.base_link)


def _urdf_path(doc_urdf):
    p = Path(doc_urdf)
    return p if p.is_absolute() else ROOT / p


def test_reach_single_target(tmp_path):
    assert main(["run", str(ROOT / "configs/robot/reach_one.toml"), "--out", str(tmp_path), "--quiet"]) == 0
    doc = json.loads((tmp_path / "result.json").read_text())
    (a,) = doc["answers"]
    for key in ("target", "outcome", "joint_angles", "urdf", "palm_link"):
        assert key in a
    assert a["outcome"] == "reachable" and a["palm_link"] == "palm"
    T = yourdfpy_fk(_urdf_path(a["urdf"]), a["joint_angles"], a["palm_link"])
    assert np.linalg.norm(T[:3, 3] - a["target"]) <= 1e-4
    assert (tmp_path / "reach.png").exists()


def test_reach_map_80_samples_through_the_runner(tmp_path):
    """An 80-sample map in 2 parallel runs, with the nonlinear cross-check on every target: every
    reachable answer verified by yourdfpy's FK; no proved-unreachable target reached by least squares."""
    base = (ROOT / "configs/robot/reach_map.toml").read_text()
    base = base.replace("samples = 10000", "samples = 80").replace("parts = 20", "parts = 2")
    base = base.replace("nonlinear_starts = 5", "nonlinear_starts = 2")
    (tmp_path / "reach_map.toml").write_text(base)
    (tmp_path / "map.sweep.toml").write_text('base = "reach_map.toml"\nname = "map"\n[grid]\n"reach.part" = [0, 1]\n')
    rows = run_sweep(tmp_path / "map.sweep.toml", tmp_path / "runs", jobs=2, quiet=True)
    assert [r["status"] for r in rows] == ["partial", "partial"]  # both outcomes in each part
    answers = [a for r in rows for a in json.loads((tmp_path / "runs" / r["folder"] / "result.json").read_text())["answers"]]
    assert sorted(a["index"] for a in answers) == list(range(80))
    out = [a["outcome"] for a in answers]
    assert out.count("reachable") > 24 and out.count("unreachable") > 12  # ~62 % / 38 % in the 10,000 map
    import yourdfpy

    urdf = _urdf_path(answers[0]["urdf"])
    u = yourdfpy.URDF.load(str(urdf), load_meshes=False)
    for a in answers:
        assert a["urdf"] == answers[0]["urdf"] and a["palm_link"] == "palm"
        if a["outcome"] == "reachable":
            u.update_cfg(np.array([a["joint_angles"][n] for n in u.actuated_joint_names]))
            assert np.linalg.norm(u.get_transform("palm", u.base_link)[:3, 3] - a["target"]) <= 1e-4
        if a["outcome"] == "unreachable":
            assert not a["nonlinear"]["reached"]
        else:
            assert a["joint_angles"] is None or a["outcome"] == "reachable"


@pytest.mark.parametrize("body, field", [
    ('[robot]\npalm_link = "hand"\n[reach]\ntarget = [0.5, 0, 0.4]\n', "robot.palm_link"),
    ('[robot]\nurdf = "missing.urdf"\n[reach]\ntarget = [0.5, 0, 0.4]\n', "robot.urdf"),
    ('[reach]\ntarget = [0.5, 0, 0.4]\ntargets = [[0.5, 0, 0.4]]\n', "reach.target"),
    ('[reach]\ntarget = [0.5, 0]\n', "reach.target"),
    ('[reach]\nbox_lower = [0, 0, 0]\nbox_upper = [1, 1, 0]\n', "reach.box_upper"),
    ('[reach]\ntarget = [0.5, 0, 0.4]\npart = 3\nparts = 2\n', "reach.part"),
])
def test_reach_config_errors_name_the_field(tmp_path, capsys, body, field):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('job = "reach"\n' + body)
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert field in err and "bad.toml" in err
    assert not (tmp_path / "out").exists()


def test_malformed_urdf_in_a_config(tmp_path, capsys):
    (tmp_path / "broken.urdf").write_text("<robot name='x'><link name='a'>")
    cfg = tmp_path / "c.toml"
    cfg.write_text('job = "reach"\n[robot]\nurdf = "broken.urdf"\n[reach]\ntarget = [0.5, 0, 0.4]\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 2
    assert "not a readable URDF" in capsys.readouterr().err


def test_cylinder_pipeline_end_to_end(tmp_path):
    assert main(["run", str(ROOT / "configs/robot/cylinder_grasp.toml"), "--out", str(tmp_path), "--quiet"]) == 0
    doc = json.loads((tmp_path / "result.json").read_text())
    assert doc["status"] == "reachable"
    ch = doc["chosen"]
    assert ch["outcome"] == "reachable" and ch["rho"] == pytest.approx(doc["search"]["top"][ch["rank"] - 1]["rho"])
    urdf = _urdf_path(doc["urdf"])
    import yourdfpy

    u = yourdfpy.URDF.load(str(urdf), load_meshes=False)
    assert set(ch["joint_angles"]) == set(u.actuated_joint_names)
    T = yourdfpy_fk(urdf, ch["joint_angles"], doc["palm_link"])
    assert np.linalg.norm(T[:3, 3] - ch["target"]) <= 1e-4
    assert T[2, 3] >= 0.18 - 1e-6  # the palm half-space
    for link, x, n in zip(ch["finger_faces"], ch["contact_points"], ch["contact_normals"]):
        Tf = yourdfpy_fk(urdf, ch["joint_angles"], link)
        face_n = Tf[:3, :3] @ np.array([-1.0, 0.0, 0.0])
        assert np.arccos(np.clip(-face_n @ np.asarray(n), -1, 1)) <= 1e-3
        # the face plane (x = -0.008 in the distal frame) passes through the contact point
        local = Tf[:3, :3].T @ (np.asarray(x) - Tf[:3, 3])
        assert abs(local[0] + 0.008) <= 1e-4 and -0.01 - 1e-4 <= local[1] <= 0.01 + 1e-4
        assert 0.015 - 1e-4 <= local[2] <= 0.048 + 1e-4
    assert (tmp_path / "posture.png").exists()


def test_reach_grid_option(tmp_path):
    cfg = tmp_path / "g.toml"
    cfg.write_text('job = "reach"\n[reach]\nbox_lower = [0.4, -0.2, 0.3]\nbox_upper = [1.3, 0.2, 0.5]\n'
                   'grid = [2, 2, 1]\n[output]\nplot = false\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    doc = json.loads((tmp_path / "o" / "result.json").read_text())
    assert doc["n_targets"] == 4 and [a["target"][0] for a in doc["answers"]] == [0.4, 0.4, 1.3, 1.3]
    assert [a["outcome"] for a in doc["answers"]][2:] == ["unreachable", "unreachable"]


def test_pipeline_rejects_with_reasons(tmp_path):
    """The cylinder out of the arm's reach: every combination rejected, each with its reason."""
    text = (ROOT / "configs/robot/cylinder_grasp.toml").read_text()
    text = text.replace("object_position = [0.55, 0.0, 0.08]", "object_position = [1.6, 0.0, 0.08]")
    text = text.replace("top = 10 ", "top = 2 ").replace("hand_attempts = 3", "hand_attempts = 1\nrestarts = 1")
    cfg = tmp_path / "far.toml"
    cfg.write_text(text)
    assert main(["run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    doc = json.loads((tmp_path / "o" / "result.json").read_text())
    assert doc["status"] == "unreachable" and doc["chosen"] is None and len(doc["rejected"]) == 2
    for r in doc["rejected"]:
        assert r["reason"].startswith(("the arm provably cannot reach", "no verified posture")), r["reason"]
        assert len(r["tries"]) == 6  # every finger assignment tried
