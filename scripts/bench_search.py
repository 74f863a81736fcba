"""Benchmark of the certified search: ours (``fast``) against the faithful paper algorithm, the
exhaustive search and the bare cost of certifying the optimum, measured side by side in one run.

Instances: the REFS paper prism (section IV-B) on cell-centre samplings from n = 36 to the paper's
n = 429, and a YCB mesh (mustard bottle, uniform samples, n = 250 ... 2000), for 2, 3 and 4 fingers.
Every measurement runs in its own process (peak memory is that process's maximal RSS) under a time
limit; ``paper`` and ``exhaustive`` run on increasing sizes until one exceeds ``--reference-limit``.
Fast-search times are the median of ``--repeat`` runs.

    python scripts/bench_search.py --out results   # full run (about an hour on 2 cores): the committed table
    python scripts/bench_search.py --quick         # ~1.5 minutes: small sizes, short limits (a temporary folder)
    python scripts/bench_search.py --parts mesh --reuse results/bench_search.csv --out results   # redo one part
    python scripts/bench_search.py --parts prism,mesh,scale --fast-only --reuse results/bench_search.csv   # fast anew, references kept
    python scripts/bench_search.py --quick --before /path/to/old/checkout   # a change's speed, before vs after
    python scripts/bench_search.py --quick --before <checkout of ed10709> --out results/before_after   # the config redesign's
    python scripts/bench_search.py --parts scale --before /path/to/old/checkout --rows mustard:4:1000,prism:5:7x3

``--parts scale --before TREE`` measures the scale rows (:data:`SCALE`: 4 fingers on the mustard bottle at
n = 1000 to 3000, 5 fingers on the prism and the bottle, 3 fingers at n = 10,000 and the paper prism), each
with ``fast`` of this checkout and with ``fast`` of ``TREE`` (the previous search, the baseline: rows of
method :data:`BASELINE`), alternating, in one run, each in its own process: their time ratio, tuple counts
and peak memory (maximal RSS) side by side; ``--rows`` picks some of them (``object:fingers:size``). A
baseline run past ``--baseline-limit`` shows as a lower bound of the ratio. The scale part needs
``--before``; without the prism or mesh parts it writes ``bench_search.md`` as the other parts do (no
``before_after.md``).

``--quick`` measures every part on small instances: 81 s on 2 cores under a load average of 2.5. It
runs the prism at n = 36 to 429 (references stopped after 10 s, none at 4 fingers), the mustard
bottle at n = 1000 (3 fingers) and 250 (4 fingers), and the two scale rows of seconds
(:data:`SCALE_QUICK`). Its measuring processes fork with rexfs already imported, so their peak memory
leaves out most of the imports'. With ``--before`` every run is measured twice, each process
importing its own rexfs, so it takes more than twice as long.

``--before TREE`` with the prism or mesh parts measures each of their runs twice, alternating, once with
the rexfs package of ``TREE`` (an older checkout) and once with this one's, and adds ``before_after.md``:
both times and their ratio per run (and the certificate's template re-solve), their median, and whether
both found the same optimum (a difference fails the benchmark).

Writes ``bench_search.md``, ``bench_search.csv`` and ``bench_search.png`` into ``--out`` (default: a
new temporary folder; ``results`` only for the full run, see scripts/_outputs.py). The YCB mesh is
found by :func:`rexfs.data.ycb_meshes`. A measurement that crashed or ended with another status
than optimal / infeasible / timeout, or a reference method that disagrees with ``fast``, fails the
benchmark: exit 1, nothing written.
"""

from __future__ import annotations

import argparse
import csv
import io
import multiprocessing as mp
import platform
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from _outputs import RESULTS, fail, output_dir

from rexfs.exit_codes import BAD_INPUT

SCRIPT = "bench_search.py"
MESH_FILE = "mustard_bottle.obj"
PRISM = [(4, 2), (5, 2), (6, 2), (6, 3), (7, 3), (10, 4), (11, 5), (11, 7), (13, 7)]
PRISM_QUICK = [(4, 2), (5, 2), (7, 3), (13, 7)]
SCALE = [("mesh", 1000, 4), ("mesh", 2000, 4), ("mesh", 3000, 4), ("prism", (7, 3), 5), ("mesh", 300, 5),
         ("mesh", 10000, 3), ("prism", (13, 7), 3)]  # --parts scale: measured against the previous search
SCALE_QUICK = [("prism", (7, 3), 5), ("prism", (13, 7), 3)]  # --quick: the rows of a second or two each
QUICK_REFERENCE_FINGERS = 3  # --quick: no references at 4 fingers (the smallest prism: paper 238 s, exhaustive 93 s)
BASELINE = "before"  # the method of a scale row's baseline: ``fast`` of the --before checkout
LONG = 30.0  # s: a fast run longer than this is not repeated (its median is itself)


def row_key(r) -> tuple:
    """A row's identity: its instance and method, and whether it is a ``--parts scale`` row (those are
    measured beside the previous search and kept apart from the prism/mesh parts' fast rows of the same
    instance)."""
    return r["object"], r["size"], r["fingers"], r["method"], r.get("part") == "scale"


def by_instance(rows) -> dict:
    """(object, size, fingers, method) -> row, a prism/mesh part's row before a scale row of the same key."""
    out = {}
    for r in sorted(rows, key=lambda r: r.get("part") != "scale"):  # scale rows first: the others overwrite
        out[row_key(r)[:4]] = r
    return out


def row_label(instance) -> str:
    """``object:fingers:size`` (``--rows``): mustard:4:1000, prism:5:7x3."""
    kind, size, m = instance
    return f"{'mustard' if kind == 'mesh' else 'prism'}:{m}:{size if kind == 'mesh' else '%dx%d' % size}"


def build(instance, mesh=None):
    from rexfs import GraspProblem
    from rexfs import wrench_set as ws

    kind, size, fingers = instance
    if kind == "prism":
        from rexfs.geometry import paper_prism

        obj, cands = paper_prism(*size)
        W = ws.paper_box(obj.measure, obj.gamma)
    else:
        from rexfs.geometry import build_object, sample_candidates

        obj = build_object({"type": "mesh", "file": str(mesh)}, base_dir=Path("."), source="bench")
        cands = sample_candidates(obj, {"method": "uniform", "count": size, "seed": 0, "margin": 0.003}, 0.5,
                                  source="bench")
        W = ws.paper_box(obj.measure, obj.gamma, origin=obj.centroid)
    return GraspProblem(cands, W, fingers, name=f"{kind}{size}")


def _use_tree(tree: str) -> None:
    """Import rexfs from ``tree`` in this (forked) measuring process instead of this checkout."""
    for name in [m for m in sys.modules if m == "rexfs" or m.startswith("rexfs.")]:
        del sys.modules[name]
    sys.path.insert(0, tree)


def _child(conn, instance, method, mesh, tree=None):
    if tree:
        _use_tree(tree)
    from rexfs import solve

    p = build(instance, mesh)
    t = time.perf_counter()
    r = solve(p, method)
    wall = time.perf_counter() - t
    out = {"status": r.status, "rho": r.rho, "contacts": list(r.contacts), "wall": wall,
           "search": r.timings.get("search"),
           "socp": r.counters.get("socp", 0), "lp": r.counters.get("lp", 0),
           "exact": r.counters.get("subproblem1", 0), "tuples": r.counters.get("tuples", 0),
           "pool": r.counters.get("pool", 0), "n": p.candidates.n, "combinations": p.combinations}
    if r.rho is not None:
        # the bare cost of certifying the optimum: its l SOCPs, (a) on our reusable clarabel
        # template, (b) each built afresh (the per-call cost of a plain clarabel SOCP)
        try:
            from rexfs.search.subproblems import Subproblem2, subproblem1
        except ImportError:  # an older checkout (--before), from before the search's own package
            from rexfs.subproblems import Subproblem2, subproblem1

        idx = np.array(r.contacts)
        reuse, fresh = [], []
        for _ in range(5):
            sp2 = Subproblem2(p.data, p.fingers)
            sp2.solve(idx, p.wrench_set.vertices[0])
            t = time.perf_counter()
            subproblem1(sp2, idx, p.wrench_set.vertices)
            reuse.append(time.perf_counter() - t)
            t = time.perf_counter()
            for w in p.wrench_set.vertices:
                Subproblem2(p.data, p.fingers).solve(idx, w)
            fresh.append(time.perf_counter() - t)
        out["certify_reuse"] = statistics.median(reuse)
        out["certify_fresh"] = statistics.median(fresh)
    out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    conn.send(out)


def measure(instance, method, limit, mesh=None, tree=None):
    ctx = mp.get_context("fork")
    a, b = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(b, instance, method, mesh, tree))
    t = time.perf_counter()
    proc.start()
    proc.join(limit)
    if proc.is_alive():
        proc.kill()
        proc.join()
        return {"status": "timeout", "wall": time.perf_counter() - t}
    if not a.poll():
        return {"status": f"crashed ({proc.exitcode})", "wall": time.perf_counter() - t}
    return a.recv()


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--reference-limit", type=float, default=None, help="seconds per paper/exhaustive run")
    ap.add_argument("--fast-limit", type=float, default=600.0)
    ap.add_argument("--repeat", type=int, default=None)
    ap.add_argument("--out", help="output folder (default: a new temporary folder; results only for the full run)")
    ap.add_argument("--parts", default=None,
                    help="what to measure now: prism, mesh, scale (comma list; default prism,mesh, and scale with --before)")
    ap.add_argument("--rows", help="with --parts scale: only these of the scale rows, e.g. mustard:4:1000,prism:5:7x3")
    ap.add_argument("--fast-only", action="store_true",
                    help="with --parts prism/mesh: measure fast only; paper and exhaustive rows come from --reuse")
    ap.add_argument("--baseline-limit", type=float, default=300.0,
                    help="seconds per run of the previous search (--parts scale)")
    ap.add_argument("--reuse", action="append", default=[],
                    help="earlier bench_search.csv file(s) whose rows stand in for the parts not run now")
    ap.add_argument("--before", help="an older checkout: the scale part's baseline; the prism and mesh parts' runs "
                                     "measured with its rexfs too (before_after.md)")
    args = ap.parse_args(argv)
    if args.before and not (Path(args.before) / "rexfs" / "__init__.py").is_file():
        fail(SCRIPT, f"--before {args.before}: no rexfs package there", BAD_INPUT)
    parts = set((args.parts or ("prism,mesh,scale" if args.before else "prism,mesh")).split(","))
    if not parts or not parts <= {"prism", "mesh", "scale"}:
        fail(SCRIPT, f"--parts {args.parts}: give prism, mesh and/or scale (a comma list)", BAD_INPUT)
    labels = {row_label(i): i for i in SCALE}
    picked = args.rows.split(",") if args.rows else [row_label(i) for i in (SCALE_QUICK if args.quick else SCALE)]
    if args.rows and ("scale" not in parts or not set(picked) <= set(labels)):
        fail(SCRIPT, f"--rows {args.rows}: give --parts scale and rows among {', '.join(labels)}", BAD_INPUT)
    if "scale" in parts and not args.before:
        fail(SCRIPT, "--parts scale measures against the previous search: give --before <older checkout>", BAD_INPUT)
    before_after = bool(args.before) and bool(parts - {"scale"})  # the prism/mesh runs measured twice
    full = parts >= {"prism", "mesh"} or bool(args.reuse)
    canonical = (not args.quick and not before_after and args.reference_limit is None and args.repeat is None
                 and args.fast_limit == 600.0 and full and not args.rows)  # any --baseline-limit: the table names it
    if before_after:  # a before / after comparison has its own committed folder: the quick run, both parts
        canonical = args.quick and full and args.reference_limit is None and args.repeat is None
        out = output_dir(SCRIPT, args.out, RESULTS / "before_after", canonical,
                         "--before with other settings than --quick")
    else:
        out = output_dir(SCRIPT, args.out, RESULTS, canonical,
                         "--quick" if args.quick else "limits, repeats or parts other than the full run's")
    mesh = None
    if parts & {"mesh", "scale"}:  # before any measurement: a missing mesh is an error, never a crashed row
        from rexfs.data import ycb_meshes
        from rexfs.errors import InputError

        try:
            mesh = ycb_meshes() / MESH_FILE
        except InputError as e:
            fail(SCRIPT, str(e), BAD_INPUT)
        if not mesh.is_file():
            fail(SCRIPT, f"{mesh}: no such mesh", BAD_INPUT)
    preimported = args.quick and not args.before  # each measuring process forks with the search imported (~1 s each)
    if preimported:
        import importlib

        import rexfs

        _ = rexfs.GraspProblem, rexfs.solve  # rexfs's lazy names: the problem and the search load now
        for name in ("rexfs.geometry", "rexfs.search.subproblems"):
            importlib.import_module(name)
    ref_limit = args.reference_limit or (10.0 if args.quick else 600.0)
    repeat = args.repeat or (1 if args.quick else 3)
    prism = PRISM_QUICK if args.quick else PRISM
    mesh3 = [1000] if args.quick else [1000, 2000]
    mesh4 = [250] if args.quick else [250, 500, 1000, 1500, 2000]
    rows = []

    before = str(Path(args.before).resolve()) if args.before else None

    def run(instance, method, limit, twice=before_after):
        """One measurement; ``twice`` (--before with the prism or mesh parts), the older checkout's first, then
        this one's."""
        if not twice:
            return measure(instance, method, limit, mesh)
        old = measure(instance, method, limit, mesh, before)
        new = measure(instance, method, limit, mesh)
        return {**new, **{f"before_{k}": old.get(k) for k in BEFORE_KEYS}}

    def fast_row(instance, twice=before_after):
        runs = [run(instance, "fast", args.fast_limit, twice)]
        if runs[0]["wall"] <= LONG:  # a long run is measured once
            runs += [run(instance, "fast", args.fast_limit, twice) for _ in range(repeat - 1)]
        ok = [r for r in runs if "rho" in r]
        if not ok:
            return runs[0]
        best = dict(ok[0])
        best["wall"] = statistics.median(r["wall"] for r in ok)
        best["search"] = statistics.median(r["search"] for r in ok)
        if twice:
            for k in ("before_wall", "before_certify_reuse", "certify_reuse"):
                vals = [r[k] for r in ok if r.get(k) is not None]
                best[k] = statistics.median(vals) if vals else None
        best["peak_mb"] = max(r["peak_mb"] for r in ok)
        return best

    reused = {}  # a later --reuse file overrides an earlier one row by row
    for path in args.reuse:
        for r in read_rows(path):
            part = "scale" if r.get("part") == "scale" or r["method"] not in ("fast", "paper", "exhaustive") else (
                "prism" if r["object"] == "prism" else "mesh")
            if part not in parts or (args.fast_only and part != "scale" and r["method"] != "fast"):
                reused[row_key(r)] = r
    rows += list(reused.values())
    for fingers in (2, 3, 4) if "prism" in parts else ():
        for size in prism:
            inst = ("prism", size, fingers)
            r = fast_row(inst)
            rows.append({"object": "prism", "size": f"{size[0]}x{size[1]}", "fingers": fingers, "method": "fast", **r})
            log(f"prism {size} m={fingers} fast: {r['status']} rho={r.get('rho')} {r['wall']:.2f}s")
        quick_skip = args.quick and fingers > QUICK_REFERENCE_FINGERS
        for method in ("paper", "exhaustive") if not (args.fast_only or quick_skip) else ():
            for size in prism:
                inst = ("prism", size, fingers)
                r = run(inst, method, ref_limit)
                rows.append({"object": "prism", "size": f"{size[0]}x{size[1]}", "fingers": fingers,
                             "method": method, **r})
                log(f"prism {size} m={fingers} {method}: {r['status']} {r['wall']:.1f}s")
                if r["status"] == "timeout":
                    break
    for fingers, sizes, limit in ((3, mesh3, args.fast_limit), (4, mesh4, 120.0)) if "mesh" in parts else ():
        for n in sizes:
            r = fast_row(("mesh", n, fingers)) if fingers == 3 else run(("mesh", n, fingers), "fast", limit)
            rows.append({"object": "mustard_bottle", "size": str(n), "fingers": fingers, "method": "fast", **r})
            log(f"mesh n={n} m={fingers} fast: {r['status']} {r['wall']:.1f}s")
            if r["status"] == "timeout":
                break
    for inst in [labels[k] for k in picked] if "scale" in parts else ():
        kind, size, fingers = inst
        obj, sz = ("mustard_bottle", str(size)) if kind == "mesh" else ("prism", "%dx%d" % size)
        new = fast_row(inst, twice=False)
        old = measure(inst, "fast", args.baseline_limit, mesh, before)  # the previous search
        for method, r in (("fast", new), (BASELINE, old)):
            rows.append({"object": obj, "size": sz, "fingers": fingers, "method": method, "part": "scale", **r})
        log(f"{row_label(inst)}: fast {new['status']} {new['wall']:.1f}s, previous {old['status']} {old['wall']:.1f}s")
    rows = list({row_key(r): r for r in rows}.values())  # the latest wins
    bad = failures(rows)
    if bad:
        for b in bad:
            log(f"FAILED: {b}")
        fail(SCRIPT, f"{len(bad)} failed measurement(s) or disagreement(s); nothing written")
    write(rows, out, ref_limit, repeat, args.quick, args.baseline_limit, " ".join(sys.argv[1:] if argv is None else argv),
          args.fast_only, preimported)
    print(f"wrote {out / 'bench_search.md'}")
    if before_after:
        print(write_before_after(rows, out, args))
    return 0


BEFORE_KEYS = ("status", "rho", "contacts", "wall", "certify_reuse")


def _same_as_before(r) -> bool:
    """Whether the older checkout found what this one found (status; rho to 1e-9; contacts)."""
    if r["status"] == "timeout" or r.get("before_status") == "timeout":
        return True
    return r.get("before_status") == r["status"] and (r.get("rho") is None or (
        abs(r["rho"] - r["before_rho"]) <= 1e-9 * abs(r["before_rho"]) and r["contacts"] == r["before_contacts"]))


def write_before_after(rows, out: Path, args) -> str:
    """``before_after.md``: each run's time with the older checkout and with this one, and the ratio."""
    from rexfs.io import write_text_atomic

    md = ["# Before and after: the certified search's speed", "",
          f"`python scripts/bench_search.py{' --quick' if args.quick else ''} --before <older checkout>` on "
          f"{platform.machine()} ({mp.cpu_count()} cores), {time.strftime('%Y-%m-%d')}: each run measured with the "
          "older checkout's rexfs and then with this one's, alternating, each in its own process. Ratio = after / "
          "before (below 1: faster now). Certify: the optimum's own SOCPs on the reused clarabel template (the hot "
          "path's re-solve).", "",
          "| object | size | m | method | status | before (s) | after (s) | after / before | certify before (ms) | "
          "certify after (ms) | certify after / before | same optimum |", "|" + "---|" * 12]
    ratios, cert = [], []
    for r in rows:
        if r.get("before_wall") is None or r["status"] == "timeout" or r.get("before_status") == "timeout":
            continue
        ratio = r["wall"] / r["before_wall"]
        ratios.append(ratio)
        c0, c1 = r.get("before_certify_reuse"), r.get("certify_reuse")
        cr = c1 / c0 if c0 and c1 else None
        if cr:
            cert.append(cr)
        md.append("| " + " | ".join([r["object"], r["size"], str(r["fingers"]), r["method"], r["status"],
                                      _fmt(r["before_wall"]), _fmt(r["wall"]), _fmt(ratio),
                                      _fmt(c0 * 1e3 if c0 else None), _fmt(c1 * 1e3 if c1 else None), _fmt(cr),
                                      "yes" if _same_as_before(r) else "NO"]) + " |")
    line = (f"median after / before: runs {statistics.median(ratios):.3f} ({len(ratios)} runs)"
            + (f", certify re-solve {statistics.median(cert):.3f} ({len(cert)} runs)" if cert else ""))
    md += ["", line + "."]
    write_text_atomic(out / "before_after.md", "\n".join(md) + "\n")
    return line


def _same(f, r) -> bool:
    """Whether a reference row ``r`` finds what the fast row ``f`` found (status, rho, contacts)."""
    return f is not None and f["status"] == r["status"] and (
        r.get("rho") is None or (abs(f["rho"] - r["rho"]) <= 1e-6 * r["rho"] and f["contacts"] == r["contacts"]))


def failures(rows) -> list[str]:
    """What makes the benchmark fail: a measurement that crashed or ended with a status other than
    optimal, infeasible or timeout (the time limit is part of the design), and a finished reference
    (paper, exhaustive) that disagrees with fast."""
    by = by_instance(rows)
    out = [f"{row_key(r)}: {r['status']}" for r in rows if r["status"] not in ("optimal", "infeasible", "timeout")]
    out += [f"{k}: before {r.get('before_status')} rho {r.get('before_rho')}, after {r['status']} rho {r.get('rho')}"
            for k, r in by.items() if "before_status" in r and not _same_as_before(r)]
    for (obj, size, m, method), r in by.items():
        if method != "fast" and r["status"] != "timeout" and not _same(by.get((obj, size, m, "fast")), r):
            out.append(f"{(obj, size, m, method)}: {r['status']} rho {r.get('rho')} differs from fast")
    return out


def read_rows(path) -> list[dict]:
    """Rows of an earlier bench_search.csv, with numbers and lists parsed back."""
    import json

    out = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            row = {}
            for k, v in r.items():
                if v == "":
                    continue
                if k == "contacts":
                    row[k] = json.loads(v)
                elif k in ("object", "size", "method", "status", "part"):
                    row[k] = v
                else:
                    f = float(v)
                    row[k] = int(f) if k in ("n", "fingers", "socp", "lp", "exact", "tuples", "pool",
                                             "combinations") else f
            out.append(row)
    return out


def _fmt(x, nd=3):
    if x is None or x == "":
        return "-"
    if isinstance(x, float):
        return f"{x:.{nd}g}"
    return str(x)


SCALE_HEADING = "## Scale: fast against the previous search, same run"


def scale_table(rows) -> list[str]:
    """The ``--parts scale`` rows: fast against the previous search (the scale row of the same instance
    with another method: :data:`BASELINE`, or the method name an older table's rows carry), measured side
    by side in the same run."""
    scale = [r for r in rows if r.get("part") == "scale"]
    by = {row_key(r)[:4]: r for r in scale}
    baseline = {row_key(r)[:3]: r for r in scale if r["method"] != "fast"}
    md = ["", SCALE_HEADING, "",
          "Each row: `fast` of this checkout, then the previous search (`fast` of the `--before` checkout), each in "
          "its own process (the previous search stopped at `--baseline-limit`: > the time it ran); search = the "
          "search's own time (no problem setup, tie break or final evaluation); peak = the process's maximal RSS. "
          "Same optimum: status, rho (1e-6) and contacts equal.", "",
          "| object | size | m | status | rho | fast (s) | fast search (s) | previous (s) | previous / fast | "
          "tuples | tuples previous | peak MB | peak MB previous | same optimum |", "|" + "---|" * 14]
    for (obj, size, m, method), r in by.items():
        old = baseline.get((obj, size, m))
        if method != "fast" or old is None:
            continue
        timed_out = old["status"] == "timeout"
        ratio = (f"> {_fmt(old['wall'] / r['wall'])}" if timed_out else _fmt(old["wall"] / r["wall"])) \
            if r["status"] != "timeout" else "-"
        md.append("| " + " | ".join([
            obj, size, str(m), r["status"], _fmt(r.get("rho"), 4), _fmt(r["wall"]), _fmt(r.get("search")),
            f"> {old['wall']:.0f}" if timed_out else _fmt(old["wall"]), ratio, _fmt(r.get("tuples")),
            _fmt(old.get("tuples")), _fmt(r.get("peak_mb")), _fmt(old.get("peak_mb")),
            "-" if timed_out or r["status"] == "timeout" else ("yes" if _same(r, old) else "NO")]) + " |")
    return md


def write(rows, out: Path, ref_limit, repeat, quick, baseline_limit=300.0, command=None, fast_only=False,
          preimported=False):
    from rexfs.io import write_text_atomic
    from rexfs.viz.plots import plot_scaling

    keys = ["object", "size", "n", "fingers", "method", "part", "status", "rho", "contacts", "wall", "search", "socp",
            "lp", "exact", "tuples", "pool", "combinations", "certify_reuse", "certify_fresh", "peak_mb"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    write_text_atomic(out / "bench_search.csv", buf.getvalue())
    by = by_instance(rows)
    md = ["# Certified search benchmark", "",
          f"`python scripts/bench_search.py {command if command is not None else ('--quick' if quick else '--out results')}` "
          f"on {platform.machine()} "
          f"({mp.cpu_count()} cores), {time.strftime('%Y-%m-%d')}. Fast times: median of {repeat} (one run past "
          f"{LONG:.0f} s); references: one run "
          f"each, limit {ref_limit:.0f} s. Certify = the optimum's own l SOCPs (reuse: on our updated clarabel "
          "template; fresh: each SOCP built anew). Peak memory: the measuring process's maximal RSS."
          + (" `--quick`: the measuring processes fork with rexfs already imported, so their peak memory leaves "
             "out most of the imports' (about 100 MB less than a full run's)." if preimported else "")
          + (" `--fast-only`: the paper and exhaustive times are an earlier run's (the --reuse file), so their "
             "ratios to fast compare two runs, not one" if fast_only else ""), "",
          "| object | size | n | m | status | rho | fast (s) | exact solves | SOCPs | tuples | peak MB | paper (s) | "
          "exhaustive (s) | paper / fast | exhaustive / fast | fast / certify (reuse) | fast / certify (fresh) |",
          "|" + "---|" * 17]
    for r in rows:
        if r["method"] != "fast" or by[row_key(r)[:4]] is not r:  # a scale row beside a part's own: its table
            continue
        key = (r["object"], r["size"], r["fingers"])
        pa, ex = by.get(key + ("paper",)), by.get(key + ("exhaustive",))

        def ref(x):
            if x is None:
                return "-", None
            if x["status"] == "timeout":
                return f"> {ref_limit:.0f}", None
            return _fmt(x["wall"]), x["wall"]

        pa_s, pa_t = ref(pa)
        ex_s, ex_t = ref(ex)
        wall = r.get("wall")
        ok = "rho" in r
        md.append("| " + " | ".join([
            r["object"], r["size"], _fmt(r.get("n")), str(r["fingers"]), r["status"],
            _fmt(r.get("rho"), 4), _fmt(wall), _fmt(r.get("exact")), _fmt(r.get("socp")), _fmt(r.get("tuples")),
            _fmt(r.get("peak_mb")), pa_s, ex_s,
            _fmt(pa_t / wall) if ok and pa_t else "-", _fmt(ex_t / wall) if ok and ex_t else "-",
            _fmt(wall / r["certify_reuse"]) if ok and r.get("certify_reuse") else "-",
            _fmt(wall / r["certify_fresh"]) if ok and r.get("certify_fresh") else "-"]) + " |")
    # agreement of the optimum between methods
    md += ["", "Agreement: every instance where `paper` or `exhaustive` finished gives the same status, rho and "
           "contacts as `fast`:", ""]
    for (obj, size, m, method), r in sorted(by.items()):
        if method == "fast" or r["status"] == "timeout":
            continue
        same = _same(by.get((obj, size, m, "fast")), r)
        md.append(f"- {obj} {size}, {m} fingers, {method}: {'same' if same else 'DIFFERENT'} "
                  f"({r['status']}, rho {_fmt(r.get('rho'), 6)})")
    m4 = [r for r in rows if r["object"] == "mustard_bottle" and r["fingers"] == 4 and "rho" in r and r["wall"] <= 120]
    if m4:
        md += ["", f"Largest mesh n certified with 4 fingers within 2 minutes: **{max(r['n'] for r in m4)}**."]
    if any(r.get("part") == "scale" and r["method"] != "fast" for r in rows):
        md += scale_table(rows)
    write_text_atomic(out / "bench_search.md", "\n".join(md) + "\n")
    pr = [r for r in rows if r["object"] == "prism" and "n" in r and r.get("part") != "scale"]  # scale: its table
    if not pr:
        return
    series = {}
    for r in pr:
        series.setdefault((r["method"], r["fingers"]), {})[r["n"]] = r["wall"]
    ns = sorted({r["n"] for r in pr})
    table = [{"n": n, **{f"{meth} m={m}": s.get(n) for (meth, m), s in series.items()}} for n in ns]
    plot_scaling(out / "bench_search.png", table, x="n", ys={k: k for k in table[0] if k != "n"},
                 xlabel="candidates n", ylabel="wall time (s)", title="Paper prism: wall time against candidates",
                 logy=True, logx=True)


if __name__ == "__main__":
    sys.exit(main())
