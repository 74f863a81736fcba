"""The documentation site (mkdocs.yml, docs/) builds with ``strict: true`` -- no broken link or anchor, no
docstring mkdocstrings cannot read -- and shows what it promises: the config reference generated from the
schemas (every job kind, the fields' descriptions), one tutorial per job kind with its pictures, the
committed benchmark tables as pages, and the API reference from the docstrings. The README is the front
door: short, with the quickstart commands CI runs, a Python example that runs, and the way to extend rexfs."""

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
TUTORIALS = ["search", "closure", "reach", "grasp", "simulate", "forces", "sweeps"]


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
    for name in TUTORIALS:  # every tutorial shows a picture the site carries
        page = (site / "tutorials" / name / "index.html").read_text()
        pictures = re.findall(r'src="\.\./\.\./img/([\w.-]+\.png)"', page)
        assert pictures and all((site / "img" / p).stat().st_size > 10_000 for p in pictures), name
    assert "What it solves" in (site / "getting-started" / "index.html").read_text()
    api = (site / "api" / "index.html").read_text()
    assert "rexfs.problem.candidates.Candidates" in api and "from_arrays" in api and "squeeze_postures" in api
    benchmarks = (site / "benchmarks" / "index.html").read_text()
    assert "table1/" in benchmarks and "Lab notes" in benchmarks
    assert "REFS Table I" in (site / "benchmarks" / "table1" / "index.html").read_text()  # a committed table, as a page
    assert "toy" in (site / "architecture" / "index.html").read_text()
    assert "10.1109/TASE.2006.873200" in (site / "cite" / "index.html").read_text()


def test_the_readme_is_a_front_door_with_the_commands_ci_runs():
    assert len(README.splitlines()) <= 200
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert ci == 'python3 -m venv .venv && .venv/bin/pip install ".[test]" && .venv/bin/python -m pytest'
    assert ci in README.splitlines()  # quickstart command 2, verbatim
    assert ("python3 -m venv .venv && .venv/bin/pip install . && .venv/bin/rexfs run configs/paper_prism3d.toml "
            "--out /tmp/rexfs-quickstart") in README.splitlines()
    picture = re.search(r"!\[[^]]*\]\(([^)]+\.png)\)", README).group(1)
    assert (ROOT / picture).stat().st_size > 10_000
    assert "## Extending rexfs" in README and "tests/search/test_registries.py" in README
    for link in re.findall(r"\]\((docs/[^)#]+)", README):  # the links into the manual name its pages
        assert (ROOT / link).exists(), link
    assert not re.search(r"issue [0-9]", README + "".join(p.read_text() for p in (ROOT / "docs").rglob("*.md")), re.I)


def test_the_readme_python_example_runs(tmp_path, monkeypatch, capsys):
    code = re.search(r"## From Python\n\n```python\n(.*?)```", README, re.S).group(1)
    assert len(code.splitlines()) <= 12
    monkeypatch.chdir(ROOT)
    exec(compile(code.replace("/tmp/rexfs-case1", str(tmp_path / "case1")), "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert out.startswith("SearchResult(status='optimal', rho=0.2858 N, contacts=[17, 36, 52]")
    assert "'rank': 2" in out and (tmp_path / "case1" / "certificate.json").exists()
