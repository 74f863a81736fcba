"""Property-based: generated configs, candidate CSVs and result files thrown at the CLI in process.

Whatever the input, ``rexfs.cli.main`` returns one of the documented exit codes (never 70, the
internal error: that would be a bug), prints no traceback, lets no exception escape, and after
exit 2 (bad input) has written nothing to ``--out``. Tiny problems (<= 8 candidates, 2D, 2-3
fingers) keep the whole file well under a minute.
"""

import contextlib
import copy
import io
import json
import shutil
import tempfile
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rexfs.cli import main

ALLOWED = {0, 1, 2, 3, 4}

CSV = "x,y,nx,ny\n-1,0,-1,0\n1,0,1,0\n0,1,0,1\n0,-1,0,-1\n1,0.5,1,0\n-1,-0.5,-1,0\n"
BASE = {
    "name": "tiny",
    "candidates": {"file": "cands.csv"},
    "task": {"vertices": [[0.1, 0.0, 0.02], [-0.1, 0.0, -0.02], [0.0, -0.2, 0.0]]},
    "grasp": {"fingers": 2, "mu": 0.5},
    "search": {"progress": False},
    "output": {"plot": False},
}
KNOWN_FIELDS = ["name", "job", "candidates.file", "candidates.normals", "task.type", "task.vertices", "task.origin",
                "task.scale", "task.points", "task.weight", "task.region", "task.size", "task.sides", "grasp.fingers",
                "grasp.mu", "grasp.contact", "grasp.torsional_mu", "grasp.cone_edges", "search.method", "search.tol",
                "search.top", "search.criterion", "search.jobs", "search.progress", "output.plot", "refine.enabled",
                "sampling.count", "object.type", "object.vertices", "base", "grid", "cases"]

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow],
                    database=None)

numbers = st.one_of(
    st.sampled_from([0, 1, 2, 3, -1, 0.0, 0.5, -0.5, 1e-300, 1e-9, 1e9, 1e15, 1e16, -1e300, 1e300, 2 ** 62,
                     float("nan"), float("inf"), float("-inf"), 5e-324]),
    st.integers(-10, 10),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
)
words = st.sampled_from(["auto", "fast", "paper", "exhaustive", "modified", "point", "soft", "frictionless",
                         "vertices", "hull", "gravity", "paper_planar", "paper_box", "max", "total", "inward",
                         "outward", "search", "closure", "reach", "ball", "box", "", "..", "cands.csv", "\u00e9\u00e9"])
scalars = st.one_of(numbers, words, st.booleans(), st.text(max_size=8))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=5), inner, max_size=3)),
                      max_leaves=12)
plausible = st.sampled_from([1, 2, 3, 4, 0.1, 0.3, 1.0, 1e-6, 1e-3, True, False, "auto", "fast", "exhaustive",
                             "paper", "point", "frictionless", "max", "total", "outward", "search"])
vectors = st.lists(st.lists(numbers, min_size=0, max_size=4), min_size=0, max_size=4)


def _set(doc, dotted, value):
    parts = dotted.split(".")
    t = doc
    for p in parts[:-1]:
        if not isinstance(t.get(p), dict):
            t[p] = {}
        t = t[p]
    t[parts[-1]] = value


@st.composite
def config_documents(draw):
    """A TOML document: the valid tiny base with random edits (known or random keys, any values,
    sections deleted), as text; or plain garbage text / bytes."""
    kind = draw(st.sampled_from(["edited", "edited", "edited", "text", "bytes"]))
    if kind == "text":
        return draw(st.text(max_size=200)).encode("utf-8", "surrogatepass")
    if kind == "bytes":
        return draw(st.binary(max_size=200))
    doc = copy.deepcopy(BASE)
    for _ in range(draw(st.sampled_from([0, 1, 1, 1, 2, 2, 3, 4]))):
        op = draw(st.sampled_from(["known", "known", "vector", "random", "delete"]))
        if op == "delete":
            key = draw(st.sampled_from(sorted(doc)))
            doc.pop(key, None)
        elif op == "vector":
            _set(doc, draw(st.sampled_from(["task.vertices", "task.origin", "task.points"])), draw(vectors))
        else:
            field = draw(st.sampled_from(KNOWN_FIELDS)) if op == "known" else draw(
                st.text(alphabet="abcdefg.", min_size=1, max_size=10).filter(lambda s: all(s.split("."))))
            _set(doc, field, draw(st.one_of(plausible, values)))
    try:
        return tomli_w.dumps(doc).encode()
    except (TypeError, ValueError):  # e.g. a key tomli_w cannot write
        return tomli_w.dumps(BASE).encode()


@st.composite
def csv_files(draw):
    """Candidate CSVs: random headers (subsets, duplicates, unknown names), rows of numbers and junk,
    or raw bytes."""
    if draw(st.integers(0, 5)) == 0:
        return draw(st.binary(max_size=200))
    cols = draw(st.one_of(
        st.just(["x", "y", "nx", "ny"]), st.just(["x", "y", "nx", "ny", "mu", "label"]),
        st.lists(st.sampled_from(["x", "y", "z", "nx", "ny", "nz", "mu", "label", "X", " y", "w", ""]),
                 min_size=0, max_size=7)))
    cell = st.one_of(st.sampled_from(["0", "1", "-1", "0.5", "1_0", "nan", "inf", "1e400", "1e-320", "", "abc",
                                      "2.5", " 3 ", "\ufeff1", "0x10"]),
                     st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers(-3, 3).map(str))
    rows = draw(st.lists(st.lists(cell, min_size=len(cols), max_size=len(cols) + draw(st.integers(0, 1))),
                         min_size=0, max_size=8))
    text = "\n".join(",".join(r) for r in [cols] + rows) + "\n"
    if draw(st.booleans()):  # mostly-valid rows: the square with one cell replaced
        lines = CSV.splitlines()
        i = draw(st.integers(1, len(lines) - 1))
        parts = lines[i].split(",")
        parts[draw(st.integers(0, 3))] = draw(cell)
        lines[i] = ",".join(parts)
        text = "\n".join(lines) + "\n"
    prefix = draw(st.sampled_from(["", "\ufeff"]))
    return (prefix + text).encode("utf-8", "surrogatepass")


def run_cli(argv):
    """main(argv) in process with stdout / stderr captured; no exception may escape it."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def check(code, out, err, out_dir=None):
    assert code in ALLOWED, f"exit {code}: {err[-2000:]}"
    assert "Traceback" not in err and "Traceback" not in out, err[-2000:]
    if code == 2:
        assert all(line.startswith("rexfs: error: ") for line in err.strip().splitlines()), err  # one per problem
        if out_dir is not None:
            assert not Path(out_dir).exists(), f"exit 2 but {out_dir} was written"


@SETTINGS
@given(config_documents())
def test_generated_configs(raw):
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "cands.csv").write_text(CSV)
        cfg = d / "case.toml"
        cfg.write_bytes(raw)
        out = d / "out"
        check(*run_cli(["run", str(cfg), "--out", str(out), "--quiet"]), out)
        code, o, e = run_cli(["sweep", str(cfg), "--out", str(d / "sweep"), "--quiet", "--jobs", "1"])
        check(code, o, e, d / "sweep")


@SETTINGS
@given(csv_files(), st.sampled_from([2, 3]))
def test_generated_candidate_csvs(raw, fingers):
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "cands.csv").write_bytes(raw)
        doc = copy.deepcopy(BASE)
        doc["grasp"]["fingers"] = fingers
        cfg = d / "case.toml"
        cfg.write_text(tomli_w.dumps(doc))
        out = d / "out"
        check(*run_cli(["run", str(cfg), "--out", str(out), "--quiet"]), out)
        code, o, e = run_cli(["evaluate", str(cfg), "--contacts", ",".join(map(str, range(fingers)))])
        check(code, o, e)


@pytest.fixture(scope="module")
def result_folder():
    """A real result folder (result.json, certificate.json) of the tiny problem."""
    d = Path(tempfile.mkdtemp(prefix="rexfs-prop-"))
    (d / "cands.csv").write_text(CSV)
    (d / "case.toml").write_text(tomli_w.dumps(BASE))
    code, _, err = run_cli(["run", str(d / "case.toml"), "--out", str(d / "res"), "--quiet"])
    assert code == 0, err
    assert (d / "res" / "certificate.json").is_file()
    yield d / "res"
    shutil.rmtree(d, ignore_errors=True)


json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=6)),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=16)


@st.composite
def tampered_files(draw, result_folder):
    """(file name, bytes): random JSON of any shape, a real document with one entry replaced, or junk."""
    name = draw(st.sampled_from(["certificate.json", "result.json"]))
    original = json.loads((result_folder / name).read_text())
    kind = draw(st.sampled_from(["any", "edit", "edit", "junk"]))
    if kind == "junk":
        return name, draw(st.binary(max_size=100))
    if kind == "any":
        return name, json.dumps(draw(json_values)).encode()
    doc = copy.deepcopy(original)
    for _ in range(draw(st.integers(1, 3))):
        key = draw(st.sampled_from(sorted(doc))) if isinstance(doc, dict) and doc else None
        if key is None:
            break
        if isinstance(doc[key], dict) and doc[key] and draw(st.booleans()):
            sub = draw(st.sampled_from(sorted(doc[key])))
            doc[key][sub] = draw(json_values)
        elif draw(st.integers(0, 4)) == 0:
            del doc[key]
        else:
            doc[key] = draw(json_values)
    return name, json.dumps(doc).encode()


def _tampered_runs(result_folder, command):
    """Copies of the real result folder with one file replaced by a generated one, fed to ``command``."""
    @SETTINGS
    @given(tampered_files(result_folder))
    def inner(tampered):
        name, raw = tampered
        with tempfile.TemporaryDirectory() as d:
            run = Path(d) / "run"
            shutil.copytree(result_folder, run)
            (run / name).write_bytes(raw)
            command(run, Path(d))

    inner()


def test_generated_result_files_report(result_folder):
    _tampered_runs(result_folder, lambda run, d: check(*run_cli(["report", str(run), "--out", str(d / "report")]),
                                                        d / "report" if not run.exists() else None))


def test_generated_result_files_verify(result_folder):
    _tampered_runs(result_folder, lambda run, d: check(*run_cli(["verify", str(run)])))
