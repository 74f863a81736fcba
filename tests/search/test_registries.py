"""The registries keep their promise: a search method and a contact model registered under new names
are asked for their capabilities, never their names -- a toy method (the fast search's code under
another name) ranks the top K, its certificate verifies, and the grasp pipeline searches with it; a
toy contact model (a point contact under another name) takes the margins; and a method without those
capabilities is refused where they are needed, naming the field."""

import json
from dataclasses import dataclass
from pathlib import Path

import pytest
import tomli_w

from rexfs.cli import main
from rexfs.config.common import read_toml
from rexfs.experiments.runner import resolve_paths
from rexfs.problem.contacts.base import CONTACT_MODELS
from rexfs.problem.contacts.point import PointContact
from rexfs.search import fast
from rexfs.search.methods import METHODS, Method

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def toys(monkeypatch):
    monkeypatch.setitem(METHODS, "toy", Method("toy", fast.search, ranking=True, certificates=True))
    monkeypatch.setitem(METHODS, "plain", Method("plain", fast.search))  # no ranking, no certificates

    @dataclass(frozen=True)
    class ToyContact(PointContact):
        kind: str = "toy"

    monkeypatch.setitem(CONTACT_MODELS, "toy", ToyContact)


def _config(tmp_path, name, src, **sections):
    doc = resolve_paths(read_toml(src), src.parent)
    for key, value in sections.items():
        doc.setdefault(key, {}).update(value)
    doc["output"] = {"plot": False}
    path = tmp_path / f"{name}.toml"
    path.write_text(tomli_w.dumps(doc))
    return path


def test_a_new_method_ranks_and_verifies_and_a_new_contact_model_takes_the_margins(toys, tmp_path):
    cfg = _config(tmp_path, "toy", ROOT / "configs" / "example_case1.toml",
                  search={"method": "toy", "top": 3, "progress": False},
                  grasp={"contact": "toy", "normal_tolerance_deg": 1.0})
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    res = json.loads((tmp_path / "out" / "result.json").read_text())
    assert res["method"] == "toy" and len(res["top"]) == 3 and res["status"] == "optimal"
    assert main(["verify", str(tmp_path / "out")]) == 0


def test_a_method_without_the_capabilities_is_refused_where_they_are_needed(toys, tmp_path, capsys):
    cfg = _config(tmp_path, "plain", ROOT / "configs" / "example_case1.toml",
                  search={"method": "plain", "top": 3, "progress": False})
    assert main(["run", str(cfg), "--out", str(tmp_path / "p"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "top" in err and "toy" in err and "plain" in err  # names the methods that rank
    grasp = _config(tmp_path, "g", ROOT / "configs" / "robot" / "panda_gripper_box.toml", search={"method": "plain"})
    assert main(["run", str(grasp), "--out", str(tmp_path / "g"), "--quiet"]) == 2
    assert "search.method" in capsys.readouterr().err


def test_the_grasp_pipeline_searches_with_the_configured_method(toys, tmp_path, monkeypatch):
    calls = []
    original = fast.search
    monkeypatch.setitem(METHODS, "toy", Method("toy", lambda *a, **k: calls.append(1) or original(*a, **k),
                                               ranking=True, certificates=True))
    cfg = _config(tmp_path, "panda", ROOT / "configs" / "robot" / "panda_gripper_box.toml", search={"method": "toy"})
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert calls and json.loads((tmp_path / "out" / "result.json").read_text())["status"] == "reachable"


def test_margins_ask_the_contact_model():
    from rexfs.problem.contacts.base import ContactModel

    assert ContactModel("point").robust_normals and not ContactModel("soft", 0.01).robust_normals
    assert not ContactModel("frictionless").robust_normals
