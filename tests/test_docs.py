"""The documentation site (mkdocs.yml, docs/) builds with ``strict: true`` -- no broken link, no missing
README section, no docstring mkdocstrings cannot read -- and shows what it promises: the config
reference generated from the schemas (every job kind, the fields' descriptions), the README's sections
in the tutorials, their pictures, and the API reference from the docstrings."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_site_builds_strict_and_holds_the_generated_reference(tmp_path):
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)], cwd=ROOT,
                         capture_output=True, text=True, env=env, timeout=240)
    assert run.returncode == 0, run.stderr[-3000:]
    config = (site / "config" / "index.html").read_text()
    from rexfs.cli import schemas

    for job in schemas():
        assert f"<code>{job}</code>" in config
    assert "<code>hand_search</code>" in config and "palm poses outside the object" in config  # a field, described
    grasp = (site / "tutorials" / "grasp" / "index.html").read_text()
    assert "Collision avoidance" in grasp and "../../img/grasp_cylinder.png" in grasp
    assert (site / "img" / "grasp_cylinder.png").stat().st_size > 10_000
    assert "What it solves" in (site / "getting-started" / "index.html").read_text()
    api = (site / "api" / "index.html").read_text()
    assert "rexfs.problem.candidates.Candidates" in api and "from_arrays" in api and "squeeze_postures" in api
