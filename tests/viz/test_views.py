"""``view.html`` in a real headless browser (Debian's chromium through selenium, offline): a 3D and a
2D search, a closure and a reach result each load from ``file://``, draw a non-blank canvas, report
the numbers of contacts, cones and candidates of their ``result.json``, and fetch nothing over the
network; and ``rexfs view``.

``REXFS_SCREENS=DIR`` also saves the screenshots there and adds the grasp pipeline (18 s)
(``scripts/screens.py`` writes ``results/screens/``).
"""

from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from rexfs.cli import main

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
SCREENS = os.environ.get("REXFS_SCREENS")

# a small 3D search: the paper prism on a coarse sampling, top 3 grasps, polished
PRISM = """
name = "prism_view"
[object]
type = "paper_prism"
[sampling]
cells = [3, 2]
[task]
type = "paper_box"
[grasp]
fingers = 3
mu = 0.3
[search]
method = "fast"
top = 3
progress = false
[refine]
enabled = true
max_steps = 3
"""
CLOSURE = """
job = "closure"
name = "sphere_view"
[closure]
shape = "sphere"
radius = 1.0
contacts = 3
mu = 0.5
cone = "linearized"
cone_edges = 4
seed = 0
"""


@pytest.fixture(scope="module")
def browser():
    # never skipped: .ci/run installs Debian's chromium and chromium-driver, the test extra selenium
    assert CHROMIUM and DRIVER, "needs chromium and chromedriver on PATH (apt-get install chromium chromium-driver)"
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1000,700",
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-first-run"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"performance": "ALL", "browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    driver.set_network_conditions(offline=True, latency=0, throughput=0)  # as on a machine without network
    yield driver
    driver.quit()


def _run(config: Path | str, out: Path, tmp_path: Path) -> dict:
    if isinstance(config, str):
        path = tmp_path / f"{out.name}.toml"
        path.write_text(config)
        config = path
    assert main(["run", str(config), "--out", str(out), "--quiet"]) == 0
    return json.loads((out / "result.json").read_text())


def _look(driver, out: Path, name: str, page: str = "view.html") -> dict:
    """Load ``out/page``; returns the body's data attributes once the scene is drawn, after the
    checks every view passes."""
    from PIL import Image
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get_log("performance")  # drop what came before
    driver.get((out / page).as_uri())
    body = driver.find_element("tag name", "body")
    WebDriverWait(driver, 15).until(lambda d: body.get_attribute("data-ready") == "1"
                                    or body.get_attribute("data-error"))
    assert body.get_attribute("data-error") is None, body.get_attribute("data-error")
    png = driver.get_screenshot_as_png()
    if SCREENS:
        Path(SCREENS).mkdir(parents=True, exist_ok=True)
        (Path(SCREENS) / f"{name}.png").write_bytes(png)
    canvas = np.asarray(Image.open(io.BytesIO(png)).convert("L"), float)
    assert canvas.std() > 5, "blank canvas"
    urls = [json.loads(e["message"])["message"].get("params", {}).get("request", {}).get("url", "")
            for e in driver.get_log("performance")]
    assert not [u for u in urls if u.startswith(("http:", "https:", "ws:", "wss:"))], "network request made"
    severe = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert not severe, severe
    layers = [b.get_attribute("data-layer") for b in driver.find_elements("css selector", "input[data-layer]")]
    return {k: body.get_attribute(f"data-{k}") for k in ("contacts", "cones", "candidates")} | {
        "layers": layers, "nodes": json.loads(body.get_attribute("data-layers"))}


def test_search_view(browser, tmp_path):
    doc = _run(PRISM, tmp_path / "search", tmp_path)
    assert {"scene", "view"} <= set(doc["files"])
    seen = _look(browser, tmp_path / "search", "search_prism_top3")
    assert seen["contacts"] == seen["cones"] == str(len(doc["contacts"]))
    assert seen["candidates"] == str(doc["problem"]["candidates"])
    assert {"object", "candidates", "contacts", "cones", "forces", "rank2", "rank3", "polished"} <= set(seen["layers"])
    assert doc["refined"]["status"] == "improved"
    before = browser.get_screenshot_as_png()
    browser.find_element("css selector", 'input[data-layer="cones"]').click()  # a layer switched off
    assert browser.get_screenshot_as_png() != before


def test_search_view_2d(browser, tmp_path):
    doc = _run(ROOT / "configs/example_case1.toml", tmp_path / "case1", tmp_path)
    seen = _look(browser, tmp_path / "case1", "search_case1_2d")
    assert seen["contacts"] == seen["cones"] == str(len(doc["contacts"]))
    assert seen["candidates"] == str(doc["problem"]["candidates"]) and "object" in seen["layers"]


def test_closure_view(browser, tmp_path):
    doc = _run(CLOSURE, tmp_path / "closure", tmp_path)
    seen = _look(browser, tmp_path / "closure", "closure_sphere_3")
    assert seen["contacts"] == seen["cones"] == str(len(doc["contact_points"])) == str(doc["n_contacts"])
    assert seen["candidates"] == "0" and "forces" in seen["layers"]


def test_reach_view(browser, tmp_path):
    doc = _run(ROOT / "configs/robot/reach_one.toml", tmp_path / "reach", tmp_path)
    seen = _look(browser, tmp_path / "reach", "reach_one")
    assert doc["counts"]["reachable"] == 1 and {"robot", "frames", "targets"} <= set(seen["layers"])
    assert seen["contacts"] == seen["cones"] == seen["candidates"] == "0"


def check_grasp_view(browser, tmp_path):
    """The grasp pipeline's view (18 s): a step of scripts/screens.py, not of the suite."""
    doc = _run(ROOT / "configs/robot/cylinder_grasp.toml", tmp_path / "grasp", tmp_path)
    seen = _look(browser, tmp_path / "grasp", "grasp_cylinder")
    assert seen["contacts"] == seen["cones"] == str(len(doc["chosen"]["contacts"]))
    assert {"robot", "object", "frames"} <= set(seen["layers"])


def test_view_command(tmp_path, capsys, monkeypatch):
    """``rexfs view``: the folder served on 127.0.0.1 (the address printed; no display: no browser
    started); a folder without a view is one error line and exit 2."""
    import urllib.request

    from rexfs.viz.scene import serve

    (tmp_path / "view.html").write_text("<!DOCTYPE html><title>x</title>")
    server = serve(tmp_path)
    try:
        host, port = server.server_address
        assert host == "127.0.0.1"
        with urllib.request.urlopen(f"http://{host}:{port}/view.html", timeout=5) as r:
            assert r.read() == (tmp_path / "view.html").read_bytes()
    finally:
        server.shutdown()
    assert main(["view", str(tmp_path), "--no-browser", "--timeout", "0.1"]) == 0
    assert "http://127.0.0.1:" in capsys.readouterr().out
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("webbrowser.open", lambda url: pytest.fail("a text browser started in the terminal"))
    assert main(["view", str(tmp_path), "--timeout", "0.1"]) == 0
    assert "no graphical browser" in capsys.readouterr().err
    for bad in (tmp_path / "missing", tmp_path / "view.html", tmp_path.parent):
        assert main(["view", str(bad)]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_failed_view_never_loses_the_result(tmp_path, monkeypatch):
    from helpers import write_square

    import rexfs.viz.scene

    cfg = write_square(tmp_path)
    assert main(["run", str(cfg), "--out", str(tmp_path / "ok"), "--quiet"]) == 0  # candidates only, no object
    assert json.loads((tmp_path / "ok/result.json").read_text())["files"]["view"] == "view.html"

    def boom(*args):
        raise RuntimeError("no GPU today")

    monkeypatch.setattr(rexfs.viz.scene, "search_scene", boom)
    assert main(["run", str(cfg), "--out", str(tmp_path / "bad"), "--quiet"]) == 0
    doc = json.loads((tmp_path / "bad/result.json").read_text())
    assert doc["status"] == "optimal" and doc["plot_error"] == "view failed: no GPU today"
    assert "view" not in doc["files"] and not (tmp_path / "bad/view.html").exists()


if SCREENS:  # scripts/screens.py runs this file with REXFS_SCREENS set: the grasp view is one of its pictures
    test_grasp_view = check_grasp_view
