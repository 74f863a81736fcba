"""Every bundled config, run by two source trees side by side: the behavior table of a redesign.

    python scripts/config_table.py --before /path/to/old/checkout --out results

runs each file under ``configs/`` (``*.sweep.toml`` with ``rexfs sweep``, the others with
``rexfs run``) once with the package of ``--before`` and once with this checkout's, and compares
what each result says: the status, rho (relative 1e-9), the contacts (search: candidate indices;
closure: contact points to 1e-6) and, for reachability, the per-target answers. It writes
``config_table.md`` (a row per result file, sweeps expanded) and exits 1 when any row differs.
``--only SUBSTRING`` restricts the configs (a quick check; refused for ``results/``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _outputs import ROOT, RESULTS, fail, output_dir  # noqa: E402
from rexfs.io import write_text_atomic  # noqa: E402

SCRIPT = "config_table.py"
RHO_RTOL = 1e-9
POINT_ATOL = 1e-6


def run_tree(tree: Path, config: Path, out: Path) -> tuple[int, float]:
    """Run ``config`` (an absolute path) with the rexfs package found in ``tree``; return (exit code, seconds)."""
    verb = "sweep" if config.name.endswith(".sweep.toml") else "run"
    env = dict(os.environ, PYTHONPATH=str(tree))
    t0 = time.perf_counter()
    # run in ``tree``: ``python -m`` puts the working folder first on sys.path, ahead of PYTHONPATH
    proc = subprocess.run([sys.executable, "-m", "rexfs", verb, str(config), "--out", str(out), "--quiet"],
                          cwd=tree, env=env, capture_output=True, text=True)
    if proc.returncode not in (0, 1, 3, 4):
        print(proc.stderr[-2000:], file=sys.stderr)
    return proc.returncode, time.perf_counter() - t0


def summary(result: dict) -> dict:
    """What must not change: status, rho, contacts, per-target reach answers."""
    row = {"job": result.get("job"), "status": result.get("status"), "rho": result.get("rho"),
           "method": result.get("method")}
    if "contacts" in result:
        row["contacts"] = result["contacts"]
    elif "chosen" in result and isinstance(result["chosen"], dict):
        row["contacts"] = result["chosen"].get("contacts")
    elif "contact_points" in result:
        row["points"] = result["contact_points"]
    if "answers" in result:
        row["answers"] = [a.get("outcome", a.get("status")) for a in result["answers"]]
    return row


def collect(out: Path) -> dict[str, dict]:
    """Every result.json under ``out``, keyed by its path relative to ``out``."""
    return {str(p.parent.relative_to(out)) or ".": summary(json.loads(p.read_text())) | {"folder": p.parent}
            for p in sorted(out.rglob("result.json"))}


def verified(tree: Path, row: dict | None) -> str:
    """``rexfs verify`` (of ``tree``) on a search result's folder: ``verified``, or why not."""
    if row is None or row.get("job") != "search":
        return "-"
    if not (row["folder"] / "certificate.json").is_file():  # methods without certificates: paper, exhaustive, ...
        return f"no certificate ({row.get('method')} writes none)"
    env = dict(os.environ, PYTHONPATH=str(tree))
    proc = subprocess.run([sys.executable, "-m", "rexfs", "verify", str(row["folder"])], cwd=tree, env=env,
                          capture_output=True, text=True)
    return "verified" if proc.returncode == 0 else f"**verify exit {proc.returncode}**"


def renamed(before: dict) -> str:
    """The status the config redesign gives what the old version called ``before["status"]``: a reach job's
    ``done`` became the outcome all its targets share, else ``partial``; a grasp job's
    ``none_reachable`` became ``unreachable``. Any other word is unchanged."""
    if before["status"] == "done" and before.get("answers") is not None:
        outcomes = set(before["answers"])
        return outcomes.pop() if len(outcomes) == 1 else ("partial" if outcomes else "unknown")
    return {"none_reachable": "unreachable"}.get(before["status"], before["status"])


def same(a: dict | None, b: dict | None) -> tuple[bool, str]:
    if a is None or b is None:
        return False, "missing"
    if renamed(a) != b["status"]:
        return False, f"status {a['status']} -> {b['status']}"
    ra, rb = a.get("rho"), b.get("rho")
    if (ra is None) != (rb is None):
        return False, f"rho {ra} -> {rb}"
    if ra is not None and not math.isclose(ra, rb, rel_tol=RHO_RTOL, abs_tol=0.0):
        return False, f"rho {ra:.12g} -> {rb:.12g}"
    if a.get("contacts") != b.get("contacts"):
        return False, f"contacts {a.get('contacts')} -> {b.get('contacts')}"
    pa, pb = a.get("points"), b.get("points")
    if (pa is None) != (pb is None) or (pa is not None and (len(pa) != len(pb) or any(
            abs(x - y) > POINT_ATOL for p, q in zip(pa, pb) for x, y in zip(p, q)))):
        return False, "contact points differ"
    if a.get("answers") != b.get("answers"):
        return False, "reach answers differ"
    return True, ""


def _commit(tree: Path) -> str:
    """The checkout's commit (and whether it has local changes), or 'not a git checkout'."""
    try:
        head = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(tree), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "not a git checkout"
    return f"commit {head}" + (" with local changes" if dirty else "")


def shown(row: dict) -> tuple[str, str]:
    rho = "" if row.get("rho") is None else f"{row['rho']:.10g}"
    if row.get("contacts") is not None:
        return rho, ",".join(map(str, row["contacts"]))
    if row.get("points") is not None:
        return rho, f"{len(row['points'])} points"
    if row.get("answers") is not None:
        ans = row["answers"]
        return rho, f"{ans.count('reachable')}/{len(ans)} reachable"
    return rho, ""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", required=True, help="a checkout (folder holding rexfs/) of the old version")
    ap.add_argument("--only", default="", help="only configs whose path contains this")
    ap.add_argument("--out", help="folder for config_table.md (default: a new temporary folder)")
    args = ap.parse_args(argv)
    before = Path(args.before).resolve()
    if not (before / "rexfs" / "__init__.py").is_file():
        fail(SCRIPT, f"--before {before}: no rexfs package there", 2)
    out = output_dir(SCRIPT, args.out, RESULTS, canonical=not args.only, settings="--only")
    configs = sorted(p for p in (ROOT / "configs").rglob("*.toml")
                     if args.only in str(p.relative_to(ROOT)))
    rows, bad = [], 0
    with tempfile.TemporaryDirectory(prefix="rexfs-config-table-") as tmp:
        for config in configs:
            rel = config.relative_to(ROOT)
            res = {}
            for side, tree in (("before", before), ("after", ROOT)):
                folder = Path(tmp) / side / str(rel).replace("/", "__")
                code, secs = run_tree(tree, config, folder)
                res[side] = (code, secs, collect(folder) if folder.exists() else {})
            keys = sorted(set(res["before"][2]) | set(res["after"][2]))
            if not keys:
                keys = ["."]
            for key in keys:
                a, b = res["before"][2].get(key), res["after"][2].get(key)
                ok, why = same(a, b)
                ok = ok and res["before"][0] == res["after"][0]
                why = why or ("" if ok else f"exit {res['before'][0]} -> {res['after'][0]}")
                proof = verified(ROOT, b)
                if proof.startswith("**"):
                    ok, why = False, why or proof
                bad += not ok
                rho, what = shown(b or a or {})
                name = str(rel) if key == "." else f"{rel} : {key}"
                status = (b or a or {}).get("status", "")
                if ok and a["status"] != b["status"]:
                    status = f"{b['status']} (was {a['status']})"
                rows.append((name, (b or a or {}).get("job", ""), status, rho, what,
                             "same" if ok else f"**differs**: {why}", proof))
            print(f"{rel}: {len(keys)} result(s), before {res['before'][1]:.1f} s, after {res['after'][1]:.1f} s",
                  flush=True)
    commits = {side: _commit(tree) for side, tree in (("before", before), ("after", ROOT))}
    lines = ["# Every bundled config, run by two versions side by side", "",
             f"Before: {commits['before']}; after: {commits['after']}.", "",
             f"`python scripts/config_table.py --before <checkout of the old version> --out results`; "
             f"rho compared to {RHO_RTOL:g} relative, closure contact points to {POINT_ATOL:g}, reachability "
             "answers target by target, exit codes too; every certificate the new version writes (the `fast` "
             "method's) is checked by `rexfs verify`. The two status words the redesign renamed are compared as "
             "renamed (a reach job's `done` is now the outcome its targets share, else `partial`; a grasp job's "
             "`none_reachable` is now `unreachable`); such rows say `(was ...)`.", "",
             f"{len(rows) - bad} of {len(rows)} results the same.", "",
             "| config : run | job | status | rho | contacts | before vs after | `rexfs verify` (after) |",
             "|---|---|---|---|---|---|---|"]
    lines += [f"| {' | '.join(r)} |" for r in rows]
    write_text_atomic(out / "config_table.md", "\n".join(lines) + "\n")  # the differing rows too: the record
    if bad:
        fail(SCRIPT, f"{bad} of {len(rows)} results differ (table written to {out / 'config_table.md'}):\n"
             + "\n".join(f"  {r[0]}: {r[5]}" for r in rows if r[5] != "same"))
    print(f"{len(rows)} results the same, every certificate verified; wrote {out / 'config_table.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
