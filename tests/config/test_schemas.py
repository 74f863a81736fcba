"""Config schemas (rexfs.config): a config with several mistakes reports all of them in one run, each
naming the file and the dotted field, through the CLI (exit 2, nothing written) and the API; every job
kind's schema is exported as JSON Schema (``rexfs schema JOB``) that the bundled configs satisfy."""

import json
from pathlib import Path

import jsonschema
import pytest

from rexfs.cli import main
from rexfs.config.common import read_toml
from rexfs.errors import InputError
from rexfs.experiments.runner import expand_sweep
from rexfs.jobs import JOBS, job_of

ROOT = Path(__file__).resolve().parents[2]

SEARCH = """\
[object]
type = "paper_case1"
[task]
type = "paper_planar"
[grasp]
fingers = 3
mu = -0.3
friction = 1
[search]
tol = "small"
"""
CLOSURE = 'job = "closure"\n[closure]\nshape = "sphere"\nmu = -1\ncontacts = 2.5\nspeed = 2\n'
REACH = 'job = "reach"\n[robot]\nfoo = 1\n[reach]\ntarget = [0.5, 0.0]\nparts = 0\n'
GRASP = """\
job = "grasp"
[object]
type = "cylinder"
radius = 0.04
height = 0.1
[grasp]
fingers = 3
mu = -0.5
[search]
top = "ten"
[pipeline]
object_position = [0.5, 0.0]
what = 1
"""
MISTAKES = {  # config, the fields named (in any order), a word of each message
    "search": (SEARCH, {"grasp.friction": "unknown key", "grasp.mu": ">= 0", "search.tol": "must be a number"}),
    "closure": (CLOSURE, {"closure.mu": "> 0", "closure.contacts": "integer", "closure.speed": "unknown key"}),
    "reach": (REACH, {"robot.foo": "unknown key", "reach.target": "3 components", "reach.parts": "> 0"}),
    "grasp": (GRASP, {"grasp.mu": ">= 0", "search.top": "must be a number", "pipeline.object_position": "3 components",
                      "pipeline.what": "unknown key"}),
}


def _write(tmp_path, text, name="bad.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("job", MISTAKES)
def test_every_mistake_is_reported_by_the_cli_in_one_run(tmp_path, capsys, job):
    text, fields = MISTAKES[job]
    cfg = _write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == len(fields), lines
    named = {}
    for line in lines:  # rexfs: error: FILE: FIELD: MESSAGE
        assert line.startswith(f"rexfs: error: {cfg}: "), line
        field, message = line[len(f"rexfs: error: {cfg}: "):].split(": ", 1)
        named[field] = message
    assert set(named) == set(fields)
    for field, word in fields.items():
        assert word in named[field], (field, named[field])
    assert "allowed: " in next(m for m in named.values() if m.startswith("unknown key"))
    assert not out.exists()


@pytest.mark.parametrize("job", MISTAKES)
def test_every_mistake_is_reported_by_the_api(tmp_path, job):
    text, fields = MISTAKES[job]
    cfg = _write(tmp_path, text)
    doc = read_toml(cfg)
    with pytest.raises(InputError) as e:
        job_of(doc, str(cfg)).parse(doc, str(cfg), tmp_path)
    assert {p.field for p in e.value.problems} == set(fields)
    assert all(p.source == str(cfg) for p in e.value.problems)
    assert str(e.value).splitlines()[0] == str(e.value.problems[0])  # the first line: a whole problem


def test_checks_that_need_values_are_collected_too(tmp_path, capsys):
    """A bad candidate file and an unknown palm link: both found after the structure passed."""
    cfg = _write(tmp_path, GRASP.replace("mu = -0.5", "mu = 0.5").replace('top = "ten"', "top = 2")
                 .replace("[0.5, 0.0]", "[0.5, 0.0, 0.1]").replace("what = 1\n", "")
                 .replace("[object]\ntype = \"cylinder\"\nradius = 0.04\nheight = 0.1\n",
                          "[candidates]\nfile = \"missing.csv\"\n")
                 + '[robot]\npalm_link = "no_such_link"\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "candidates.file" in err and "robot.palm_link" in err and len(err.strip().splitlines()) == 2


def test_a_number_refused_is_not_also_of_the_wrong_type(tmp_path, capsys):
    cfg = _write(tmp_path, SEARCH.replace("mu = -0.3", "mu = nan").replace('tol = "small"', "tol = 1e-6"))
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and "grasp.mu: must be finite" in lines[0] and "grasp.friction" in lines[1]


def test_a_sweep_reports_every_mistake(tmp_path, capsys):
    sweep = _write(tmp_path, 'bogus = 1\n[grid]\n"grasp.mu" = []\n', "s.sweep.toml")
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "base: required" in err and "bogus: unknown key" in err and "grid.grasp.mu: must not be empty" in err


def _schema(capsys, job) -> dict:
    assert main(["schema", job]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("job", [*JOBS, "sweep"])
def test_rexfs_schema_prints_json_schema(capsys, job):
    schema = _schema(capsys, job)
    jsonschema.Draft202012Validator.check_schema(schema)
    assert "properties" in schema and schema["additionalProperties"] is False
    for name, section in schema.get("$defs", {}).items():
        assert section["additionalProperties"] is False, name
    assert "null" not in json.dumps(schema)  # TOML has no null: an optional key is one left out


def test_an_unknown_job_has_no_schema(capsys):
    assert main(["schema", "quantum"]) == 2
    capsys.readouterr()


def test_bundled_configs_satisfy_their_schema_and_a_typo_does_not(capsys):
    schemas = {job: _schema(capsys, job) for job in [*JOBS, "sweep"]}
    files = sorted((ROOT / "configs").rglob("*.toml"))
    assert len(files) > 20
    for path in files:
        doc = read_toml(path)
        job = "sweep" if path.name.endswith(".sweep.toml") else job_of(doc).name
        jsonschema.validate(doc, schemas[job])  # raises on a mismatch
        if job == "sweep":  # and every run of it
            for run in expand_sweep(path)[1]:
                jsonschema.validate(run.document, schemas[job_of(run.document).name])
        typo = {**doc, "speling": 1}
        with pytest.raises(jsonschema.ValidationError, match="speling"):
            jsonschema.validate(typo, schemas[job])
    doc = read_toml(ROOT / "configs" / "example_case1.toml")
    doc["grasp"]["friction"] = 0.3
    with pytest.raises(jsonschema.ValidationError, match="friction"):
        jsonschema.validate(doc, schemas["search"])


def test_a_reader_that_goes_away_is_not_an_internal_error():
    """``rexfs schema search | head -c 10``: the closed pipe ends the command quietly."""
    import os
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "rexfs", "schema", "search"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=dict(os.environ, PYTHONPATH=str(Path(__file__).parents[2])))
    proc.stdout.close()  # before the schema is written: the write meets a broken pipe
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 0 and err == "", err
