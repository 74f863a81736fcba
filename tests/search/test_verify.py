"""``rexfs verify`` against forgeries: every tampering of a real prism run is rejected, naming what
failed; the untampered run passes; the problem is rebuilt from the run's config, never the
certificate's word."""

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from rexfs.cli import main
from rexfs.problem.resolved import load_resolved, problem_digest

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "paper_prism3d_coarse.toml"  # n = 105, 3 fingers, 64 W_R vertices


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("prism") / "run"
    assert main(["run", str(CONFIG), "--out", str(out), "--top", "3", "--quiet"]) == 0
    return out


def _load(d, name):
    return json.loads((d / name).read_text())


def _dump(d, name, obj):
    (d / name).write_text(json.dumps(obj))


def _edit(name, fn):
    def tamper(d):
        obj = _load(d, name)
        fn(obj)
        _dump(d, name, obj)
    return tamper


def _result(fn):
    return _edit("result.json", fn)


def _cert(fn):
    return _edit("certificate.json", fn)


def _raw(name, text):
    def tamper(d):
        (d / name).write_text(text)
    return tamper


def _redigest(d):
    r = _load(d, "result.json")
    r["problem"]["digest"] = problem_digest(load_resolved(d).problem)
    _dump(d, "result.json", r)


def _csv_edit(fn, redigest=True):
    """Edit candidates.csv rows (a list of dicts) and, like a careful forger, recompute the digest."""
    def tamper(d):
        with open(d / "candidates.csv") as fh:
            rows = list(csv.DictReader(fh))
        fn(rows)
        with open(d / "candidates.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        if redigest:
            _redigest(d)
    return tamper


def _config_edit(old, new, redigest=True):
    def tamper(d):
        text = (d / "config.toml").read_text()
        assert old in text
        (d / "config.toml").write_text(text.replace(old, new, 1))
        if redigest:
            _redigest(d)
    return tamper


def _set(path, value):
    def fn(obj):
        t = obj
        for k in path[:-1]:
            t = t[k]
        t[path[-1]] = value(t[path[-1]]) if callable(value) else value
    return fn


def _both(*fns):
    def tamper(d):
        for f in fns:
            f(d)
    return tamper


def _second_best_as_optimal(r):
    r["rho"], r["contacts"] = r["top"][1]["rho"], r["top"][1]["contacts"]
    r["top"] = r["top"][1:]


def _swap(lst, i, j):
    lst[i], lst[j] = lst[j], lst[i]


def _not_contact(d, k=0):
    used = {c for t in _load(d, "result.json")["top"] for c in t["contacts"]}
    return [i for i in range(105) if i not in used][k]


def _better_candidate(d):
    """Move a non-contact candidate onto a contact's place with friction 5: a better grasp exists."""
    r = _load(d, "result.json")
    src, dst = r["contacts"][0], _not_contact(d)

    def fn(rows):
        rows[dst] = dict(rows[src], mu="5.0")
        rows[dst]["x"] = repr(float(rows[src]["x"]) + 1e-3)
    _csv_edit(fn)(d)


def _rho_cap_infeasible(c):
    c["rho_cap"] = 1e-9


def _deep(n):
    return "[" * n + "]" * n


# name -> (tampering, a word the rejection must contain)
FORGERIES = {
    # the claim in result.json
    "rho lowered 5 %": (_result(_set(["rho"], lambda v: v * 0.95)), "rho"),
    "rho raised 5 %": (_result(_set(["rho"], lambda v: v * 1.05)), "rho"),
    "rho lowered in result and top": (_both(_result(_set(["rho"], lambda v: v * 0.95)),
                                            _result(_set(["top", 0, "rho"], lambda v: v * 0.95))), "rho"),
    "rho NaN": (_result(_set(["rho"], float("nan"))), "NaN"),
    "rho Infinity": (_result(_set(["rho"], float("inf"))), "Infinity"),
    "rho a string": (_result(_set(["rho"], "0.69")), "rho"),
    "rho null while optimal": (_result(_set(["rho"], None)), "rho"),
    "rho negative": (_result(_set(["rho"], -0.5)), "rho"),
    "second best claimed optimal": (_result(_second_best_as_optimal), "not proved"),
    "contacts repeated": (_result(_set(["contacts"], lambda c: [c[0], c[0], c[2]])), "contacts"),
    "contacts out of range": (_result(_set(["contacts"], lambda c: [c[0], c[1], 999])), "contacts"),
    "contacts too few": (_result(_set(["contacts"], lambda c: c[:2])), "contacts"),
    "contacts floats": (_result(_set(["contacts"], lambda c: [float(x) for x in c])), "contacts"),
    "contacts of another combination": (_result(_set(["contacts"], [0, 1, 2])), "top[0]"),
    "status infeasible, claim kept": (_result(_set(["status"], "infeasible")), "infeasible"),
    "forged infeasible claim": (_result(lambda r: r.update(status="infeasible", rho=None, contacts=[],
                                                            top=None)), "not proved"),
    "forged infeasible with rho_cap": (_both(_result(lambda r: r.update(status="infeasible", rho=None,
                                                                         contacts=[], top=None)),
                                             _cert(_rho_cap_infeasible)), "not proved"),
    "status unknown word": (_result(_set(["status"], "certified")), "status"),
    "problem block deleted": (_result(lambda r: r.pop("problem")), "problem"),
    "problem digest changed": (_result(_set(["problem", "digest"], "0" * 64)), "digest"),
    "problem block a string": (_result(_set(["problem"], "prism")), "problem"),
    "top rank 1 dropped": (_result(lambda r: r.__setitem__("top", r["top"][1:])), "top[0]"),
    "top ranks swapped": (_result(lambda r: _swap(r["top"], 1, 2)), "top[2]"),
    "top entry duplicated": (_result(lambda r: r["top"].__setitem__(2, r["top"][1])), "twice"),
    "top rank 3 rho lowered": (_result(_set(["top", 2, "rho"], lambda v: v * 0.97)), "rho"),
    "top with a 4th entry": (_result(lambda r: r["top"].append({"rank": 4, "rho": 0.9, "contacts": [0, 1, 2]})),
                             "top"),
    "top rank 3 other contacts": (_result(_set(["top", 2, "contacts"], [0, 1, 2])), "incumbents"),
    "job relabelled closure": (_result(_set(["job"], "closure")), "closure"),
    "method relabelled exhaustive": (_result(_set(["method"], "exhaustive")), "certificate"),
    "result.json a list": (_raw("result.json", "[1, 2, 3]"), "result.json"),
    "result.json null": (_raw("result.json", "null"), "result.json"),
    "result.json truncated": (lambda d: (d / "result.json").write_text((d / "result.json").read_text()[:200]),
                              "result.json"),
    "result.json missing": (lambda d: (d / "result.json").unlink(), "result.json"),
    # the evidence in certificate.json
    "certificate a list": (_raw("certificate.json", "[]"), "certificate.json"),
    "certificate null": (_raw("certificate.json", "null"), "certificate.json"),
    "certificate deeply nested": (_raw("certificate.json", _deep(100_000)), "certificate.json"),
    "certificate missing": (lambda d: (d / "certificate.json").unlink(), "certificate.json"),
    "format changed": (_cert(_set(["format"], "rexfs-certificate/1")), "format"),
    "duals empty": (_cert(_set(["duals"], [])), "not proved"),
    "duals truncated": (_cert(_set(["duals"], lambda y: y[:3])), "not proved"),
    "dual with NaN": (_cert(lambda c: c["duals"][7].__setitem__(2, float("nan"))), "NaN"),
    "force with Infinity": (_cert(lambda c: c["incumbents"][1]["per_vertex"][9]["forces"][0].__setitem__(
        1, float("-inf"))), "Infinity"),
    "duals of wrong width": (_cert(_set(["duals"], lambda y: [v[:5] for v in y])), "duals"),
    "duals a dict": (_cert(_set(["duals"], {"a": 1})), "duals"),
    "only the first vertex entry, rho lowered": (
        _both(_cert(lambda c: c["incumbents"][0].__setitem__("per_vertex", c["incumbents"][0]["per_vertex"][:1])),
              _result(_set(["rho"], 0.409)), _result(_set(["top", 0, "rho"], 0.409))), "64 vertices"),
    "one of 64 vertex entries deleted": (_cert(lambda c: c["incumbents"][0]["per_vertex"].pop(17)), "64 vertices"),
    "worst vertex dropped, rho lowered": (
        _both(_cert(lambda c: c["incumbents"][0]["per_vertex"].pop(0)),
              _result(_set(["rho"], lambda v: v * 0.9)), _result(_set(["top", 0, "rho"], lambda v: v * 0.9))),
        "vertices"),
    "forces halved": (_cert(lambda c: c["incumbents"][0]["per_vertex"][3].__setitem__(
        "forces", (0.5 * np.array(c["incumbents"][0]["per_vertex"][3]["forces"])).tolist())), "balance"),
    "forces rotated off the cone": (_cert(lambda c: c["incumbents"][0]["per_vertex"][5].__setitem__(
        "forces", np.roll(np.array(c["incumbents"][0]["per_vertex"][5]["forces"]), 1, axis=1).tolist())), "vertex 5"),
    "forces of wrong shape": (_cert(lambda c: c["incumbents"][0]["per_vertex"][0].__setitem__(
        "forces", c["incumbents"][0]["per_vertex"][0]["forces"][:2])), "forces"),
    "a vertex dual zeroed": (_cert(lambda c: c["incumbents"][0]["per_vertex"][0].__setitem__(
        "dual", [0.0] * 6) or [pv.__setitem__("dual", [0.0] * 6) for pv in c["incumbents"][0]["per_vertex"]]),
        "duals prove only"),
    "incumbent of rank 1 deleted": (_cert(lambda c: c["incumbents"].pop(0)), "incumbents"),
    "incumbent relabelled": (_cert(_set(["incumbents", 0, "contacts"], [0, 1, 2])), "incumbents"),
    "per_vertex entries as lists": (_cert(lambda c: c["incumbents"][0].__setitem__(
        "per_vertex", [[1, 2]] * 64)), "per_vertex"),
    "solver_decided vertex out of range": (_cert(_set(["solver_decided"], [{"contacts": [0, 1, 2], "vertex": 64}])),
                                           "solver_decided"),
    "solver_decided malformed": (_cert(_set(["solver_decided"], [{"contacts": "0,1,2", "vertex": 0}])),
                                 "solver_decided"),
    "solver_decided covers what the duals don't": (
        _both(_cert(_set(["duals"], lambda y: y[:50])),
              _cert(_set(["solver_decided"], [{"contacts": [0, 1, 2], "vertex": 0}]))), "not proved"),
    "certificate tolerance raised, rho lowered": (
        _both(_cert(lambda c: c.update(tolerance=0.2, claim={"rho": 0.5})), _result(_set(["rho"], lambda v: v * 0.95)),
              _result(_set(["top", 0, "rho"], lambda v: v * 0.95))), "rho"),
    # the problem in config.toml / candidates.csv
    "fingers edited, digest kept": (_config_edit("fingers = 3", "fingers = 2", redigest=False), "digest"),
    "fingers edited, digest recomputed": (_config_edit("fingers = 3", "fingers = 4"), "contacts"),
    "tol raised in config": (_config_edit("tol = 1e-06", "tol = 0.5", redigest=False), "tol"),
    "tol 1 % and second best claimed": (_both(_config_edit("tol = 1e-06", "tol = 0.01"),
                                              _result(_second_best_as_optimal)), "not proved"),
    "top lowered in config": (_config_edit("top = 3", "top = 1"), "top"),
    "W_R vertex scaled, digest recomputed": (_config_edit("-0.16,", "-0.08,"), "balance"),
    "mu of a non-contact raised, digest kept": (_csv_edit(lambda rows: rows[50].__setitem__("mu", "0.9"),
                                                          redigest=False), "digest"),
    "better candidate planted, digest recomputed": (_better_candidate, "not proved"),
    "two candidate rows swapped, digest recomputed": (_csv_edit(lambda rows: _swap(rows, 7, 8)), "vertex"),
    "config.toml missing": (lambda d: (d / "config.toml").unlink(), "config"),
    "config.toml not TOML": (_raw("config.toml", "fingers = = 3"), "TOML"),
    "candidates.csv missing": (lambda d: (d / "candidates.csv").unlink(), "candidates"),
}


def _verify(d, capsys, *extra):
    code = main(["verify", str(d), *extra])
    cap = capsys.readouterr()
    return code, cap.out + cap.err


def test_untampered_run_verifies(run, capsys):
    code, text = _verify(run, capsys)
    assert code == 0, text
    assert "certificate verified" in text and "3 claimed" in text


def test_battery_has_forty_distinct_forgeries():
    assert len(FORGERIES) >= 40


@pytest.mark.parametrize("name", list(FORGERIES))
def test_forgery_is_rejected(run, tmp_path, capsys, name):
    d = tmp_path / "forged"
    shutil.copytree(run, d)
    tamper, word = FORGERIES[name]
    tamper(d)
    code, text = _verify(d, capsys)
    assert code in (1, 2), text
    assert "Traceback" not in text
    assert word.lower() in text.lower(), text


def test_verify_against_the_users_own_config(run, tmp_path, capsys):
    """--config rebuilds the problem from the original config: same digest passes, any edit fails."""
    own = tmp_path / "own.toml"
    own.write_text(CONFIG.read_text().replace('method = "auto"', 'method = "auto"\ntop = 3'))
    code, text = _verify(run, capsys, "--config", str(own))
    assert code == 0, text
    other = tmp_path / "other.toml"
    other.write_text(own.read_text().replace("mu = 0.3", "mu = 0.31"))
    code, text = _verify(run, capsys, "--config", str(other))
    assert code == 1 and "digest" in text


def test_verifier_tolerance_is_its_own(run, capsys):
    """A stricter --tol than the run's is the verifier's to ask; out of range is refused as bad input."""
    assert _verify(run, capsys, "--tol", "1e-7")[0] == 0
    code, text = _verify(run, capsys, "--tol", "0.5")
    assert code == 2 and "--tol" in text and "VERIFICATION FAILED" not in text


def test_fails_fast_without_duals(run, tmp_path, capsys):
    """No duals: the first uncovered combination ends the check (bounded work, no minutes-long walk)."""
    import time

    d = tmp_path / "nodual"
    shutil.copytree(run, d)
    FORGERIES["duals empty"][0](d)
    t0 = time.perf_counter()
    code, text = _verify(d, capsys)
    assert code == 1 and time.perf_counter() - t0 < 10


def test_closure_and_unfinished_folders_say_what_they_are(tmp_path, capsys):
    d = tmp_path / "closure"
    d.mkdir()
    _dump(d, "result.json", {"job": "closure", "status": "feasible"})
    code, text = _verify(d, capsys)
    assert code == 2 and "closure result" in text and "VERIFICATION FAILED" not in text
    _dump(d, "result.json", {"job": "search", "status": "timeout", "method": "fast"})
    code, text = _verify(d, capsys)
    assert code == 2 and "'timeout'" in text
    code, text = _verify(tmp_path / "nowhere", capsys)
    assert code == 1 and "not a result folder" in text


def test_verifier_loop_is_numpys_any():
    """The verifier's compiled tuple check decides exactly as ``(S < t).any(axis=1)`` in numpy."""
    from rexfs.search.verify import _unproved

    rng = np.random.default_rng(3)
    nodemax = rng.random((200, 333))  # 5 blocks of 64 and a rest
    for m in (2, 3, 4, 5):
        T = rng.integers(0, 200, (500, m))
        S = nodemax[T[:, 0]].copy()
        for f in range(1, m):
            S += nodemax[T[:, f]]
        t = np.quantile(S, 0.002 * m, axis=0)  # some duals prove some tuples
        ref = ~(S < t).any(axis=1)
        assert 0 < ref.sum() < len(T)
        np.testing.assert_array_equal(_unproved(nodemax, T, t), ref)


@pytest.mark.parametrize("method", [[], {"a": 1}, 3, None])
def test_a_method_field_of_the_wrong_type_is_refused_not_a_crash(square_case, tmp_path, capsys, method):
    """result.json's ``method`` is looked up in the method registry: a list or a mapping there (a
    tampered file) is a refusal naming the field, never an internal error."""
    import json

    from rexfs.cli import main

    out = tmp_path / "run"
    assert main(["run", str(square_case), "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "result.json").read_text())
    doc["method"] = method
    (out / "result.json").write_text(json.dumps(doc))
    code = main(["verify", str(out)])
    captured = capsys.readouterr()
    assert code in (1, 2) and "internal error" not in captured.err and "method" in captured.out + captured.err
