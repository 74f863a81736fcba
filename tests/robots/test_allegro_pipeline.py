"""The bundled UR5 + Allegro configs end to end (the YCB meshes of the repository's data/ycb) with
collision avoidance off: a certified 4-finger grasp, reachable, checked by pinocchio, and again here
by yourdfpy's FK (the kinematics of the pipeline; its collision side: tests/robots/test_collision_pipeline.py)."""

import json
from pathlib import Path

import numpy as np
import pytest
import tomli_w
import yourdfpy

from rexfs.cli import main
from rexfs.config.common import read_toml
from rexfs.experiments.runner import resolve_paths  # a config copied elsewhere keeps its mesh

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name, mesh", [("ur5_allegro_mustard", "mustard_bottle"), ("ur5_allegro_drill", "power_drill")])
def test_ur5_allegro_config_end_to_end(tmp_path, monkeypatch, name, mesh):
    monkeypatch.setenv("REXFS_CACHE", str(tmp_path / "cache"))
    doc = read_toml(ROOT / "configs" / "robot" / f"{name}.toml")
    assert doc["object"]["file"] == f"../../data/ycb/{mesh}.obj"  # relative to the config file
    doc = resolve_paths(doc, ROOT / "configs" / "robot")  # the copy below is written elsewhere
    doc["output"] = {"plot": mesh == "mustard_bottle"}  # the pictures once (a sphere tip drawn as its centre)
    doc["collision"] = {"enabled": False}  # the fingertips' kinematics only
    doc["pipeline"] |= {"assignments": 24, "hand_attempts": 2}
    cfg = tmp_path / f"{name}.toml"
    cfg.write_text(tomli_w.dumps(doc))
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    res = json.loads((tmp_path / "out" / "result.json").read_text())
    assert res["status"] == "reachable" and res["search"]["status"] == "optimal"
    assert res["collision"]["enabled"] is False and "off" in res["collision"]["message"]
    ch = res["chosen"]
    assert len(ch["contacts"]) == 4 and sorted(ch["assignment"]) == [0, 1, 2, 3]
    check = res["check"]
    assert check["ok"] and check["max_position_error"] <= 1e-4 and check["joints_within_limits"]
    u = yourdfpy.URDF.load(res["urdf"], load_meshes=False)
    assert set(ch["joint_angles"]) == set(u.actuated_joint_names) and len(u.actuated_joint_names) == 22
    u.update_cfg(np.array([ch["joint_angles"][n] for n in u.actuated_joint_names]))
    for link, x, n in zip(ch["finger_faces"], ch["contact_points"], ch["contact_normals"]):
        centre = u.get_transform(link, u.base_link)[:3, 3]  # the tip sphere's centre (r = 12 mm)
        assert np.linalg.norm(centre - 0.012 * np.asarray(n) - x) <= 1e-4
    for joint in u.robot.joints:
        if joint.type == "revolute":
            assert joint.limit.lower - 1e-7 <= ch["joint_angles"][joint.name] <= joint.limit.upper + 1e-7


def test_ur5_allegro_picks_the_banana_from_the_table_collision_free(tmp_path, monkeypatch, capsys):
    """Collision avoidance on (the default): a verified grasp with no link inside the banana or the
    table by the independent check against the real mesh, the fingertips pressing at most tip_depth,
    and ``rexfs verify`` re-deriving the planes' proof from the URDF and the joint angles."""
    monkeypatch.setenv("REXFS_CACHE", str(tmp_path / "cache"))
    src = ROOT / "configs" / "robot" / "tabletop" / "ur5_allegro_banana_table.toml"
    doc = resolve_paths(read_toml(src), src.parent)
    doc["output"] = {"plot": False}
    cfg = tmp_path / "banana.toml"
    cfg.write_text(tomli_w.dumps(doc))
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["status"] == "reachable" and res["collision"]["enabled"]
    check = res["check"]["collision"]
    assert check["ok"] and check["deepest_penetration"] <= 1e-3 and check["deepest_fingertip_penetration"] <= 2e-3
    assert check["table_clearance"] >= 1e-3 - 1e-6
    assert res["check"]["ok"] and res["check"]["max_position_error"] <= 1e-4
    floating = [t for e in res["rejected"] for t in e["tries"]] + res["chosen"]["tries"]
    assert all("floating" in t for t in floating)  # the hand's postures came from the floating hand
    assert main(["verify", str(out)]) == 0
    assert "collision certificate verified" in capsys.readouterr().out
    _forge_the_ranking(out, res, tmp_path)
    _check_postures(res)
    import rexfs
    from rexfs.control import ForceController, grasp_of

    # the folder's grasp for a controller: on its table (the stable pose), W_R turned into the object frame
    assert grasp_of(out).postures == res["chosen"]["postures"] == ForceController(out).postures
    sol = rexfs.forces(out, [0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
    assert sol.status == "optimal" and sol.postures["squeeze"] == res["chosen"]["postures"]["squeeze"]
    _check_export(out, res)
    _check_fc_and_a_finger_lifted(out, res)


def _check_fc_and_a_finger_lifted(out, res):
    """The benchmark's force-closure test (``rexfs simulate --protocol fc``): the grasp holds in all six
    directions; the same grasp with the thumb lifted off (its flexion joints at their lower limits in
    the pregrasp, grasp and squeeze postures) loses the banana: the negative control."""
    import copy

    from rexfs.physics.benchmark import Protocol, fc_test
    from rexfs.problem.run_folder import RunFolder
    from rexfs.robots.chain import load_urdf
    from rexfs.robots.clearance import build_scene

    assert main(["simulate", str(out), "--protocol", "fc", "--quiet"]) == 0
    block = json.loads((out / "benchmark.json").read_text())
    assert block["success"] and all(d["held"] for d in block["directions"]), block["message"]
    ch = res["chosen"]
    chain = load_urdf(res["urdf"])
    thumb = next(link for link in ch["finger_faces"] if link.startswith("link_15"))
    flexion = [j.name for j in chain.path_to(thumb) if j.name in ch["postures"]["joints"]][1:]
    lifted = copy.deepcopy(ch["postures"])
    for key in ("pregrasp", "grasp", "squeeze"):  # no pregrasp: none found collision-free (the grasp is the start)
        if lifted.get(key) is not None:
            lifted[key].update({n: chain.joint(n).lower for n in flexion})
    placed = RunFolder(out).placement()
    scene, _ = build_scene(placed.job, placed.rotation, placed.position)
    pose = (np.array(ch["palm_rotation"]), np.array(ch["palm_position"]))
    short = Protocol(hold=0.6, creep_window=0.2)  # a banana the thumb does not hold is gone within 0.6 s
    control = fc_test(res["urdf"], res["palm_link"], pose, lifted, scene.pieces, scene.mesh, short)
    assert not control["success"] and sum(not d["held"] for d in control["directions"]) >= 3, control["message"]


def _check_export(out, res):
    """``rexfs export``: the benchmark's dictionary (numpy, allow_pickle) in the Menagerie Allegro qpos
    order, and the neutral JSON record."""
    from rexfs.robots.export import MENAGERIE_ALLEGRO
    from rexfs.spatial import quat_rotation

    ch, P = res["chosen"], res["chosen"]["postures"]
    assert main(["export", str(out), "--format", "dexgraspbench", "--quiet"]) == 0
    d = np.load(out / "grasp.dexgraspbench.npy", allow_pickle=True).item()
    assert set(d) == {"obj_path", "obj_scale", "obj_pose", "pregrasp_qpos", "grasp_qpos", "squeeze_qpos"}
    assert d["obj_path"].endswith("data/ycb/banana.obj") and d["obj_scale"] == 1.0
    assert np.allclose(quat_rotation(d["obj_pose"][3:]), res["object_pose"]["rotation"], atol=1e-9)
    assert list(MENAGERIE_ALLEGRO.values())[:5] == ["ffj0", "ffj1", "ffj2", "ffj3", "mfj0"]
    for key in ("grasp", "squeeze"):
        q = d[f"{key}_qpos"]
        assert q.shape == (23,) and np.allclose(q[:3], ch["palm_position"])
        assert np.allclose(quat_rotation(q[3:7]), ch["palm_rotation"], atol=1e-9)
        assert np.allclose(q[7:], [P[key][n] for n in MENAGERIE_ALLEGRO])
    assert main(["export", str(out), "--quiet"]) == 0
    record = json.loads((out / "grasp.export.json").read_text())
    assert record["format"] == "rexfs-grasp-export/1" and record["joint_angles"] == ch["joint_angles"]
    assert [c["finger_link"] for c in record["contacts"]] == ch["finger_faces"] and record["rho"] == ch["rho"]


def _forge_the_ranking(out, res, tmp_path):
    """``rexfs verify`` re-derives the search block's claims: a ranked combination whose rho is
    lowered, or whose contacts are swapped for two whose tip spheres would overlap (the reach test,
    re-derived from the URDF), or that is dropped from the top, fails it."""
    from rexfs.config.grasp import parse_grasp
    from rexfs.robots.verify_grasp import verify_grasp_dir

    job = parse_grasp(read_toml(out / "config.toml"), str(out / "config.toml"))
    R, p = np.array(res["object_pose"]["rotation"]), np.array(res["object_pose"]["position"])
    c = job.problem.candidates
    centres = c.points @ R.T + p + 0.012 * (c.normals @ R.T)
    kept = sorted({i for e in res["search"]["top"] for i in e["contacts"]})  # touchable ones
    d = np.linalg.norm(centres[kept][:, None] - centres[kept][None], axis=2) + np.eye(len(kept))
    a, b = np.unravel_index(np.argmin(d), d.shape)
    assert d[a, b] < 0.024  # two tip spheres (12 mm) there would overlap
    first = res["search"]["top"][0]["contacts"]
    others = [i for i in first if i not in (kept[a], kept[b])][:2]

    def forged(name, change):
        dst = tmp_path / name
        dst.mkdir()
        for f in out.iterdir():
            if f.is_file():
                (dst / f.name).write_bytes(f.read_bytes())
        doc = json.loads((dst / "result.json").read_text())
        change(doc)
        (dst / "result.json").write_text(json.dumps(doc))
        return verify_grasp_dir(dst)

    rep = forged("rho", lambda d: d["search"]["top"][0].update(rho=0.9 * d["search"]["top"][0]["rho"]))
    assert not rep.ok and any("not what Subproblem 1 gives" in m for m in rep.problems)
    rep = forged("reach", lambda d: d["search"]["top"][0].update(contacts=[kept[a], kept[b], *others]))
    assert not rep.ok and any("fails the hand's reach test" in m for m in rep.problems)
    rep = forged("dropped", lambda d: d["search"]["top"].pop(0))
    assert not rep.ok and any("search.hand_compatible" in m for m in rep.problems)


def _check_postures(res):
    """pregrasp -> grasp -> squeeze (rexfs.robots.squeeze), checked with pinocchio's own Jacobians:
    K (q_squeeze - q_grasp) = J(q_grasp)' f for the grip forces f, the grip internal, the pregrasp's
    fingertips opened back along their contacts' normals, the arm and the palm held."""
    import pinocchio as pin

    ch = res["chosen"]
    P = ch["postures"]
    grasp, squeeze, pregrasp = P["grasp"], P["squeeze"], P["pregrasp"]
    assert grasp == ch["joint_angles"] and P["stiffness"] == 5.0
    f = np.array(P["grip"]["forces"])
    X, N = np.array(ch["contact_points"]), np.array(ch["contact_normals"])
    assert np.abs(f.sum(0)).max() <= 1e-7 and (np.einsum("kd,kd->k", -f, N) >= P["grip"]["min_normal"] - 1e-9).all()
    assert P["grip"]["min_normal"] > 0
    assert P["grip"]["holds"] is True and "stiffness response" in P["grip"]["rule"]  # [pipeline] hold
    model = pin.buildModelFromUrdf(res["urdf"])
    data = model.createData()

    def q_of(angles):
        q = pin.neutral(model)
        for name, value in angles.items():
            q[model.joints[model.getJointId(name)].idx_q] = value
        return q

    q = q_of(grasp)
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    tau = np.zeros(model.nv)
    for link, x, fi in zip(ch["finger_faces"], X, f):
        fid = model.getFrameId(link)
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        r = x - data.oMf[fid].translation
        Jp = J[:3] - np.cross(r[:, None], J[3:], axis=0)
        tau += Jp.T @ fi
    for name in P["joints"]:
        j = model.joints[model.getJointId(name)]
        lo, hi = model.lowerPositionLimit[j.idx_q], model.upperPositionLimit[j.idx_q]
        expected = np.clip(grasp[name] + tau[j.idx_v] / P["stiffness"], lo, hi)
        assert squeeze[name] == pytest.approx(expected, abs=1e-9)
    arm = set(grasp) - set(P["joints"])
    assert arm and all(squeeze[n] == grasp[n] for n in arm)
    if pregrasp is not None:  # as far back as the hand could open, collision-free
        assert all(pregrasp[n] == grasp[n] for n in arm) and P["pregrasp_distance"] > 0
        pin.framesForwardKinematics(model, data, q_of(pregrasp))
        for link, x, n in zip(ch["finger_faces"], X, N):  # a 12 mm tip sphere's centre
            centre = data.oMf[model.getFrameId(link)].translation
            assert np.linalg.norm(centre - (x + (0.012 + P["pregrasp_distance"]) * n)) <= 1e-4
