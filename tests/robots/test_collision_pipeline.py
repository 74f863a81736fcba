"""The grasp pipeline with collision avoidance, end to end on the Franka Panda and its gripper (fast:
a 2-finger box grasp): a verified collision-free grasp, forged postures and planes that fail
``rexfs verify`` and pinocchio + coal's check, a box too wide for the gripper proved unreachable, and
a run with collision avoidance off that says so."""

import json
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from rexfs.cli import main
from rexfs.collision.check import check_collisions
from rexfs.config.common import read_toml
from rexfs.config.grasp import parse_grasp
from rexfs.experiments.runner import resolve_paths
from rexfs.robots.clearance import build_scene, place_object, rules_of
from rexfs.robots.verify_grasp import verify_grasp_dir

ROOT = Path(__file__).resolve().parents[2]
PANDA = ROOT / "configs" / "robot" / "panda_gripper_box.toml"


def _run(tmp_path, name, edit=None, plot=False):
    doc = resolve_paths(read_toml(PANDA), PANDA.parent)
    doc["output"] = {"plot": plot}
    if edit:
        edit(doc)
    cfg = tmp_path / f"{name}.toml"
    cfg.write_text(tomli_w.dumps(doc))
    out = tmp_path / name
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 0
    return out, json.loads((out / "result.json").read_text()), doc, str(cfg)


@pytest.fixture(scope="module")
def panda(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("panda"), "box", plot=True)


def test_the_grasp_is_collision_free_and_verifies(panda, capsys):
    out, result, _, _ = panda
    assert result["status"] == "reachable"
    block = result["collision"]
    assert block["enabled"] and block["rules"] == {"clearance": 0.001, "tip_depth": 0.002,
                                                  "tips": ["panda_leftfinger", "panda_rightfinger"], "tip_body": False}
    check = result["check"]["collision"]
    assert check["ok"] and check["deepest_penetration"] <= 1e-3 and check["table_clearance"] >= 0
    assert result["chosen"]["collision"]["verified"]["ok"] and result["chosen"]["collision"]["planes"]
    assert main(["verify", str(out)]) == 0
    assert "collision certificate verified" in capsys.readouterr().out


def test_the_view_shows_the_planes_and_the_links_clearance(panda):
    import trimesh

    out, result, _, _ = panda
    scene = trimesh.load(out / "scene.glb")
    planes = [n for n in scene.graph.nodes_geometry if n.startswith("planes-")]
    assert len(planes) == len(result["chosen"]["collision"]["planes"])
    html = (out / "view.html").read_text()
    assert "separating planes (collision certificate)" in html and "least clearance of the links" in html


def _forged(src: Path, dst: Path, change) -> Path:
    dst.mkdir()
    for f in src.iterdir():
        (dst / f.name).write_bytes(f.read_bytes())
    doc = json.loads((dst / "result.json").read_text())
    change(doc)
    (dst / "result.json").write_text(json.dumps(doc))
    return dst


def test_a_joint_turned_into_the_box_fails_verify_and_the_check(panda, tmp_path):
    out, result, doc, source = panda
    job = parse_grasp(doc, source)
    R, p, _ = place_object(job)
    scene, _ = build_scene(job, R, p)
    angles = result["chosen"]["joint_angles"]
    for delta in np.linspace(0.02, 0.6, 30):  # the shoulder pitched forward until the hand meets the box
        forged = angles | {"panda_joint2": angles["panda_joint2"] + delta}
        check = check_collisions(job.urdf, forged, scene, rules_of(job), job.chain)
        if not check["ok"] and check["deepest_penetration"] > 1e-3:
            break
    else:
        pytest.fail("no joint turn put a link into the box")
    bad = _forged(out, tmp_path / "forged", lambda d: d["chosen"]["joint_angles"].update(forged))
    rep = verify_grasp_dir(bad)
    assert not rep.ok and any("collision certificate" in m for m in rep.problems)
    assert main(["verify", str(bad)]) == 1


@pytest.mark.parametrize("how", ["moved", "turned", "dropped"])
def test_a_forged_plane_fails_verify(panda, tmp_path, how):
    out, result, _, _ = panda
    planes = result["chosen"]["collision"]["planes"]
    k = int(np.argmin([pl["gap"] for pl in planes]))

    def change(d):
        pl = d["chosen"]["collision"]["planes"]
        if how == "moved":
            pl[k]["offset"] += 0.01
        elif how == "turned":
            pl[k]["normal"] = [-v for v in pl[k]["normal"]]
        else:
            del pl[k]

    rep = verify_grasp_dir(_forged(out, tmp_path / how, change))
    assert not rep.ok and any("collision certificate" in m for m in rep.problems)


def test_forged_rules_and_pose_fail_verify(panda, tmp_path):
    out, _, _, _ = panda
    rep = verify_grasp_dir(_forged(out, tmp_path / "rules", lambda d: d["collision"]["rules"].update(clearance=0.0)))
    assert not rep.ok and "collision.rules" in rep.problems[0]
    rep = verify_grasp_dir(_forged(out, tmp_path / "pose", lambda d: d["object_pose"]["position"].__setitem__(2, 0.1)))
    assert not rep.ok and "object_pose" in rep.problems[0]


def test_a_box_wider_than_the_gripper_is_proved_infeasible_for_the_hand(tmp_path):
    def wide(doc):
        doc["object"]["extents"] = [0.05, 0.12, 0.06]  # 12 cm across: the fingers open 8 cm
        doc["pipeline"]["top"] = 2

    _, result, _, _ = _run(tmp_path, "wide", wide)
    assert result["status"] == "infeasible" and result["chosen"] is None and result["rejected"] == []
    assert "infeasible for the hand (proof)" in result["message"]
    assert result["search"]["status"] == "optimal" and 0 < result["search"]["ranked"] < 256
    assert result["search"]["hand_compatible"] == 0


def test_the_reach_balls_hold_every_fingertip_position():
    """Random postures of the Allegro hand: every fingertip sphere inside its reach ball (palm frame)."""
    from rexfs.robots.clearance import reach_balls

    cfg = ROOT / "configs" / "robot" / "ur5_allegro_mustard.toml"
    job = parse_grasp(read_toml(cfg), str(cfg))
    balls = reach_balls(job.chain, job.palm, job.faces)
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = {j.name: rng.uniform(j.lower, j.upper) for j in job.chain.joints if j.kind != "fixed"}
        poses = job.chain.fk(q)
        Rp, pp = poses[job.palm]
        for f, (c, r) in zip(job.faces, balls):
            R, p = poses[f.link]
            centre = Rp.T @ (R @ f.centre + p - pp)
            assert np.linalg.norm(centre - c) + f.radius <= r + 1e-12


def test_the_reach_test_keeps_the_tip_spheres_apart():
    """The reach test's tip rule (clearance.hand_compatible with tips_kept_apart): contacts touched by
    random postures of the Allegro whose tip spheres do not overlap always pass it, whatever the
    contacts' normals (a sphere's centre is ``x + r n``); two contacts whose spheres would overlap
    fail it and pass without it; no rule without self-collision."""
    from rexfs.robots.clearance import hand_compatible, prepare, reach_balls, tip_radii, tips_kept_apart

    cfg = ROOT / "configs" / "robot" / "ur5_allegro_mustard.toml"
    job = parse_grasp(resolve_paths(read_toml(cfg), cfg.parent), str(cfg))
    guard = prepare(job).guard
    balls, radii, apart = reach_balls(job.chain, job.palm, job.faces), tip_radii(job.faces), \
        tips_kept_apart(job.chain, job.faces, guard.model.excluded)
    assert apart.sum() == 12 and not apart.diagonal().any()  # every pair of the four fingertips
    rng, passed = np.random.default_rng(1), 0
    for _ in range(200):
        q = {j.name: rng.uniform(j.lower, j.upper) for j in job.chain.joints if j.kind != "fixed"}
        poses = job.chain.fk(q)
        centres = np.array([poses[f.link][0] @ f.centre + poses[f.link][1] for f in job.faces])
        if np.linalg.norm(centres[:, None] - centres[None], axis=2)[np.triu_indices(4, 1)].min() < 2 * radii[0]:
            continue  # overlapping tips: a posture the collision model refuses
        n = rng.normal(size=(4, 3))
        n /= np.linalg.norm(n, axis=1)[:, None]
        assert hand_compatible(centres - radii[:, None] * n, balls, n, radii, apart)
        passed += 1
    assert passed > 50
    x = np.array([[0.0, 0, 0], [0.018, 0, 0], [0.05, 0.06, 0], [0.0, 0.06, 0.03]])
    n = np.tile([0.0, 0, 1.0], (4, 1))  # the first two spheres' centres 18 mm apart: radii 12 mm overlap
    assert not hand_compatible(x, balls, n, radii, apart)
    assert hand_compatible(x, balls) and hand_compatible(x, balls, n, radii, np.zeros_like(apart))
    assert not tips_kept_apart(job.chain, job.faces, guard.model.excluded, self_collision=False).any()


def test_collision_avoidance_off_says_so(tmp_path):
    _, result, _, _ = _run(tmp_path, "off", lambda doc: doc.setdefault("collision", {}).update(enabled=False))
    assert result["collision"]["enabled"] is False and "off" in result["collision"]["message"]
    assert result["chosen"] is None or "collision" not in result["chosen"]


def test_the_random_order_baseline_costs_at_least_the_certified_optimum(tmp_path):
    """``[pipeline] order = "random"``: random feasible combinations the hand can reach, tried in the
    order drawn -- each at least the certified optimum's rho (the search's proved minimum), and the
    draw reproducible from its seed."""
    def edit(doc):
        doc["pipeline"] |= {"order": "random", "seed": 3, "top": 8}

    _, result, doc, source = _run(tmp_path, "random", edit)
    search, chosen = result["search"], result["chosen"]
    assert search["order"] == "random" and search["status"] == "optimal" and chosen is not None
    assert all(e["rho"] >= search["rho"] * (1 - 1e-9) for e in search["top"])
    assert chosen["rho"] >= search["rho"] * (1 - 1e-9) and chosen["contacts"] in [e["contacts"] for e in search["top"]]
    from rexfs.robots.clearance import prepare
    from rexfs.robots.pipeline import _random_top

    job = parse_grasp(doc, source)
    prep = prepare(job)
    again = _random_top(prep.problem, 3, job, prep)[1]  # the same draw from the same seed, its first three
    assert [[int(prep.kept[i]) for i in e["contacts"]] for e in again] == [e["contacts"] for e in search["top"][:3]]


def test_the_fallback_tries_random_feasible_combinations_once_the_ranked_ones_fail(tmp_path, monkeypatch):
    """``[pipeline] fallback = N``: when every ranked combination is rejected (here the first two,
    forced), random feasible ones are tried lowest rho first; the chosen one says ``fallback`` and costs
    at least the certified optimum, which the message names."""
    import rexfs.robots.pipeline as pipeline

    real, calls = pipeline.Reachability.check, []

    def first_two_fail(self, *args, **kwargs):
        calls.append(1)
        return (None, []) if len(calls) <= 2 else real(self, *args, **kwargs)

    monkeypatch.setattr(pipeline.Reachability, "check", first_two_fail)

    def edit(doc):
        doc["pipeline"] |= {"top": 2, "fallback": 6}

    _, result, _, _ = _run(tmp_path, "fallback", edit)
    chosen, search = result["chosen"], result["search"]
    assert result["status"] == "reachable" and chosen["fallback"] is True and len(calls) >= 3
    assert [e.get("fallback") for e in result["rejected"][:2]] == [None, None]  # the ranked two, rejected
    assert chosen["rho"] >= search["rho"] * (1 - 1e-9) and chosen["rank"] > 2
    assert "fallback" in result["message"] and f"{search['rho']:.4g}" in result["message"]


def test_a_combination_that_cannot_squeeze_is_skipped_before_the_hand(tmp_path, monkeypatch):
    """``[pipeline] min_grip``: a combination whose contacts' internal forces press some contact by
    less than that share of the largest (here the optimum, forced to 0) is rejected with that reason
    before the hand is asked (no tries), and the next one goes to the hand; ``min_grip = 0`` asks
    nothing of the kind."""
    import rexfs.robots.squeeze as squeeze

    real, calls = squeeze.grip_share, []

    def first_cannot(*args):
        calls.append(1)
        return 0.0 if len(calls) == 1 else real(*args)

    monkeypatch.setattr(squeeze, "grip_share", first_cannot)
    _, result, _, _ = _run(tmp_path, "squeeze", lambda doc: doc["pipeline"].update(top=2))
    first, second = result["rejected"][:2] if result["chosen"] is None else (result["rejected"][0], result["chosen"])
    assert first["rank"] == 1 and first["tries"] == [] and first["reason"].startswith("no squeeze")
    assert "min_grip = 0.05" in first["reason"] and second["rank"] == 2 and second["tries"]
    assert real(second["contact_points"], second["contact_normals"], 0.6) >= 0.05  # the real test passed it
    calls.clear()
    _, result, _, _ = _run(tmp_path, "no-squeeze-test", lambda doc: doc["pipeline"].update(top=1, min_grip=0.0))
    assert calls == [] and result["chosen"]["rank"] == 1


def test_a_posture_whose_springs_do_not_hold_w_r_is_rejected(tmp_path, monkeypatch):
    """``[pipeline] hold``: a posture from which the hand's stiffness model holds W_R from no grip
    force (here the first found, forced) is rejected with that reason and its postures, and the next
    combination is tried; ``hold = false`` keeps it; a singular model (the Panda's one motor:
    ``holds`` None) rejects nothing."""
    import rexfs.robots.squeeze as squeeze

    real, calls = squeeze.squeeze_postures, []

    def first_does_not_hold(*args, **kwargs):
        out = real(*args, **kwargs)
        calls.append(out["grip"]["holds"])
        if len(calls) == 1:
            out["grip"]["holds"] = False
        return out

    monkeypatch.setattr(squeeze, "squeeze_postures", first_does_not_hold)
    _, result, _, _ = _run(tmp_path, "hold", lambda doc: doc["pipeline"].update(top=2))
    first = result["rejected"][0]
    assert first["rank"] == 1 and "[pipeline] hold" in first["reason"] and first["postures"]["grip"]["holds"] is False
    assert (result["chosen"] or result["rejected"][1])["rank"] == 2  # the next one tried
    assert calls[0] is None  # the Panda's real answer: singular, rejects nothing
    calls.clear()
    _, result, _, _ = _run(tmp_path, "keep", lambda doc: doc["pipeline"].update(top=1, hold=False))
    assert result["chosen"]["rank"] == 1 and result["chosen"]["postures"]["grip"]["holds"] is False
