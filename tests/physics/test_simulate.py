"""The physics check in MuJoCo (rexfs.physics): a certified grasp holds at every W_R vertex with
MuJoCo's contact forces equal to the plan, the negative controls slip, a margin-certified grasp holds
where the nominal optimum slips (under margins), and ``rexfs simulate`` exits as documented.

MuJoCo is the independent party: its contact solver, not rexfs, decides the tangential forces. The
instance is the paper prism on a coarse grid with four vertices of eq. (12)'s box, so each test runs
a few dozen simulations."""

import json

import numpy as np
import pytest

from rexfs import solve
from rexfs.cli import main
from rexfs.config.search import parse_config
from rexfs.physics import check
from rexfs.physics.check import plan
from rexfs.physics.simulate import HOLD_SLIP, Simulator

BOX = np.array([[1, 1, 1, 1, 1, 1], [-1, 1, -1, 1, -1, 1], [1, -1, -1, -1, 1, 1], [-1, -1, 1, 1, 1, -1]], float)
# four vertices of eq. (12)'s box for the prism (s g = 0.16, 0.8 gamma s g = 0.12)
DOC = {"name": "prism", "object": {"type": "paper_prism"}, "sampling": {"cells": [5, 1]},
       "task": {"vertices": (BOX * [0.16, 0.16, 0.16, 0.12, 0.12, 0.12]).tolist()}, "grasp": {"fingers": 3, "mu": 0.3}}


def config(**margins):
    doc = json.loads(json.dumps(DOC))
    doc["grasp"].update({k: v for k, v in margins.items() if k == "friction_margin"})
    doc["task"].update({k: v for k, v in margins.items() if k == "load_margin"})
    return parse_config(doc, source="test", base_dir=".")


@pytest.fixture(scope="module")
def nominal():
    cfg = config()
    return cfg, solve(cfg.problem).contacts


def test_certified_optimum_holds_with_mujocos_forces_equal_to_ours_and_controls_slip(nominal):
    cfg, contacts = nominal
    res = check(cfg.problem, contacts, nominal=cfg.nominal, mesh=cfg.problem.geometry.to_trimesh(), scales=False,
                survival=False)
    assert res.collision == ["hull"] * 3  # the prism's contacts lie on its faces
    assert res.held == len(BOX) and res.status == "held"
    for v in res.vertices:
        assert v["slip"] < 1e-2 * HOLD_SLIP and v["drift"] < 1e-2 * HOLD_SLIP
        assert v["force_error"] < 1e-4  # |f_mujoco - f_plan| / rho, every finger
    assert res.controls_held == [] and all(c["slipped"] == len(BOX) for c in res.controls.values())
    doc = res.to_dict()
    assert np.allclose(doc["per_vertex"][0]["mujoco_forces"], doc["per_vertex"][0]["planned_forces"],
                       atol=1e-4 * doc["rho_planned"])


def test_zero_margin_optimum_holds_at_scale_one_and_not_beyond(nominal):
    cfg, contacts = nominal
    p, _, _ = plan(cfg.problem, contacts, mesh=cfg.problem.geometry.to_trimesh())
    sim = Simulator(p)
    assert sim.run(0).held and not sim.run(0, load=1.02).held and not sim.run(0, mu=0.98).held


def test_margin_grasp_holds_at_reduced_friction_and_raised_load_where_the_nominal_slips(nominal):
    cfg, contacts = nominal
    robust = config(friction_margin=0.1, load_margin=0.05)
    grasp = solve(robust.problem).contacts
    mesh = cfg.problem.geometry.to_trimesh()
    held = Simulator(plan(robust.problem, grasp, nominal=robust.nominal, mesh=mesh)[0])
    slip = Simulator(plan(cfg.problem, contacts, mesh=mesh)[0])
    for j in range(len(BOX)):
        assert held.run(j, mu=0.9, load=1.05).held
        assert not slip.run(j, mu=0.9, load=1.05).held
        assert not slip.run(j, mu=0.9).held and not slip.run(j, load=1.05).held


def test_cli_simulate_writes_physics_json_and_refuses_a_bad_folder(tmp_path, capsys):
    text = ('name = "c"\n[object]\ntype = "paper_prism"\n[sampling]\ncells = [3, 1]\n[task]\n'
            f'vertices = {DOC["task"]["vertices"][:2]}\n[grasp]\nfingers = 3\nmu = 0.3\n[output]\nplot = false\n'
            '[validate]\nphysics = true\n')
    (tmp_path / "c.toml").write_text(text)
    out = tmp_path / "run"
    assert main(["run", str(tmp_path / "c.toml"), "--out", str(out), "--quiet"]) == 0  # [validate] physics
    during = json.loads((out / "physics.json").read_text())
    assert json.loads((out / "result.json").read_text())["files"]["physics"] == "physics.json"
    assert during["status"] == "held" and during["survival"]["largest_load_factor"] >= 1.0
    assert main(["simulate", str(out), "--no-bisection"]) == 0  # re-derived from the folder
    doc = json.loads((out / "physics.json").read_text())
    assert doc["job"] == "simulate" and doc["status"] == "held" and doc["held"] == 2
    assert doc["controls_held"] == [] and doc["source"]["object"].startswith("paper_prism")
    assert doc["per_vertex"] and [v["held"] for v in doc["per_vertex"]] == [v["held"] for v in during["per_vertex"]]
    (tmp_path / "bad.toml").write_text(text.replace("physics = true", "physics = 1"))
    capsys.readouterr()
    assert main(["run", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "bad"), "--quiet"]) == 2
    assert capsys.readouterr().err.count("validate.physics") == 1
    capsys.readouterr()
    assert main(["simulate", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a result folder" in err[0]


def test_survival_bisection_measures_the_margin_bought(nominal):
    cfg, contacts = nominal
    robust = config(friction_margin=0.1, load_margin=0.05)
    mesh = cfg.problem.geometry.to_trimesh()
    bought = check(robust.problem, solve(robust.problem).contacts, nominal=robust.nominal, margins=robust.margins,
                   mesh=mesh, scales=False).survival
    none = check(cfg.problem, contacts, mesh=mesh, scales=False).survival
    res = bought["resolution"]
    assert bought["at_load_factor"] == 1.05 and bought["at_mu_factor"] == 0.9
    assert 0.9 - res <= bought["smallest_mu_factor"] <= 0.9 + 2 * res
    assert 1.05 - 2 * res <= bought["largest_load_factor"] <= 1.05 + res
    assert none["smallest_mu_factor"] == 1.0 and none["largest_load_factor"] == 1.0  # zero margin: none bought
    for sv, mu, load in ((bought, 0.9, 1.05), (none, 1.0, 1.0)):  # statics' limits (rexfs.physics.statics)
        assert sv["statics"]["smallest_mu_factor"] == pytest.approx(mu, abs=1e-6)
        assert sv["statics"]["largest_load_factor"] == pytest.approx(load, abs=1e-6)


def test_missing_mujoco_is_one_line_naming_the_extra(nominal, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    cfg, contacts = nominal
    from rexfs.errors import InputError

    with pytest.raises(InputError, match=r'rexfs\[physics\]'):
        check(cfg.problem, contacts, scales=False, survival=False)


def test_robot_result_is_simulated_with_spheres_at_the_fingertips(nominal, tmp_path):
    """A grasp job's result (object placed by a rotation and a translation, its config echo with robot
    keys): mapped back to the object frame, the same verdicts and forces as the search's own grasp."""
    from rexfs.physics import simulate_dir
    from rexfs.spatial import rpy_matrix

    cfg, contacts = nominal
    R, t = rpy_matrix(0.3, -0.2, 1.1), np.array([0.5, -0.1, 0.2])
    c = cfg.problem.candidates
    idx = list(contacts)
    doc = {"job": "grasp", "status": "reachable", "object_pose": {"position": t.tolist(), "rotation": R.tolist()},
           "chosen": {"contacts": idx, "contact_points": (c.points[idx] @ R.T + t).tolist(),
                      "contact_normals": (c.normals[idx] @ R.T).tolist()},
           "config": {"path": str(tmp_path / "g.toml"),
                      "document": {**DOC, "job": "grasp", "robot": {"palm_link": "palm"}, "pipeline": {"top": 3}}}}
    (tmp_path / "result.json").write_text(json.dumps(doc))
    sim = simulate_dir(tmp_path, scales=False, survival=False, plot_file=False).to_dict()
    own = check(cfg.problem, contacts, mesh=cfg.problem.geometry.to_trimesh(), scales=False, survival=False).to_dict()
    assert sim["status"] == "held" and sim["collision"] == own["collision"] == ["hull"] * 3
    assert sim["source"]["candidates_nearest"] == idx
    for a, b in zip(sim["per_vertex"], own["per_vertex"]):
        assert np.allclose(a["mujoco_forces"], b["mujoco_forces"], atol=1e-6 * own["rho_planned"])
