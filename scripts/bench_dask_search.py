"""One certified search on 1 and 2 local Dask workers (the manual's "One search across a Dask cluster",
docs/tutorials/sweeps.md).

The instance is the one of ``scripts/bench_search.py``: the YCB mustard bottle, ``--n`` uniform
samples (seed 0), ``--fingers`` fingers, mu = 0.5, W_R the paper box about the centroid. Measured
side by side in one run: the search in one process (``rexfs.search.solve``); on a local cluster of
each ``--workers`` count (that of ``rexfs run --dask-local N``: one thread per worker process, the
driver -- warm start, dealing, merging -- in this process); then on the last count with one worker
SIGKILLed ``--kill-after`` seconds into the search while it runs a unit. ``--repeat`` rounds, each
running every setting once (one process, then each worker count, in reverse order every other round),
so that a slow spell of the shared machine falls on one round rather than on one setting; the
speed-up is the median of the rounds' ratios. Every run must give the same status, rho (to 1e-9)
and contacts as the one-process search and a certificate that :func:`rexfs.search.verify.verify`
accepts, else the script exits 1 and writes no table. CPU seconds (driver + workers) beside the
wall times show how much of a slow-down is the machine's load.

    python scripts/bench_dask_search.py --n 2000 --out results    # results/dask_search.md (n = 2000, m = 4)
    python scripts/bench_dask_search.py --n 3000 --out results    # results/dask_search_n3000.md (any n, 1 vs 2)
    python scripts/bench_dask_search.py --n 500 --workers 1,2,4   # other counts: a temporary folder
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import signal
import statistics
import threading
import time
from pathlib import Path

from _outputs import RESULTS, fail, output_dir

from rexfs.exit_codes import BAD_INPUT

SCRIPT = "bench_dask_search.py"
README_N = 2000  # the instance of the README's command (results/dask_search.md); others: dask_search_n<N>.md


def cpu_self() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def steal() -> float:
    """CPU seconds the hypervisor has given other guests since boot, all cores together (the eighth
    field of /proc/stat's cpu line); NaN where there is no such file (not Linux)."""
    try:
        with open("/proc/stat") as f:
            return int(f.readline().split()[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def check(res, ref, problem, label: str) -> None:
    from rexfs.problem.resolved import problem_digest
    from rexfs.search.verify import verify

    same = (res.status, tuple(res.contacts)) == (ref.status, tuple(ref.contacts))
    if not same or abs(res.rho - ref.rho) > 1e-9 * ref.rho:
        fail(SCRIPT, f"{label}: {res.status} rho={res.rho} {res.contacts}, one process: "
                     f"{ref.status} rho={ref.rho} {ref.contacts}")
    claim = {**res.search_fields(), "problem": {"digest": problem_digest(problem)}}  # result.json's, as a run writes it
    rep = verify(claim, res.certificate, problem, tol=1e-6)
    if not rep.ok:
        fail(SCRIPT, f"{label}: certificate rejected: {rep.problems[0]}")


def on_cluster(problem, workers: int, kill_after: float | None = None) -> dict:
    """One search on a fresh LocalCluster; with ``kill_after``, SIGKILL the first worker that runs a
    unit once the search has run that long."""
    from rexfs.experiments.runner import dask_client
    from rexfs.search import solve

    client, cluster = dask_client(None, workers)  # the cluster of --dask-local
    with cluster, client:
        pids = client.run(os.getpid)
        cpu0 = client.run(cpu_self)
        killed, stop = {}, threading.Event()

        def killer():
            t0 = time.monotonic()
            while not stop.wait(0.02):
                busy = [w for w, keys in client.processing().items() if any("_run_unit" in str(k) for k in keys)]
                if busy and time.monotonic() - t0 >= kill_after:
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    killed.update(worker=busy[0], at=time.monotonic() - t0)
                    return

        thread = threading.Thread(target=killer) if kill_after is not None else None
        if thread:
            thread.start()
        c0, s0, t0 = cpu_self(), steal(), time.perf_counter()
        try:
            res = solve(problem, "fast", dask=client)
        finally:
            wall, stolen = time.perf_counter() - t0, steal() - s0
            stop.set()
            if thread:
                thread.join()
        driver = cpu_self() - c0
        cpu1 = client.run(cpu_self)
        each = sorted((cpu1[w] - cpu0.get(w, 0.0) for w in cpu1), reverse=True)  # a restarted worker counts from 0
        return {"res": res, "wall": wall, "cpu": driver + sum(each), "killed": killed, "steal": stolen,
                "split": f"driver {driver:.1f}, workers {' + '.join(f'{c:.1f}' for c in each)}"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=README_N, help="candidates sampled on the mustard bottle")
    ap.add_argument("--fingers", type=int, default=4)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts (local processes)")
    ap.add_argument("--repeat", type=int, default=1, help="rounds: each runs every setting once (medians reported)")
    ap.add_argument("--kill-after", type=float, default=5.0,
                    help="seconds into the 2-worker kill run (the last --workers count) before SIGKILL")
    ap.add_argument("--out", help="output folder (default: a new temporary folder)")
    args = ap.parse_args(argv)
    try:
        counts = [int(w) for w in args.workers.split(",")]
    except ValueError:
        fail(SCRIPT, f"--workers {args.workers!r}: comma-separated integers", BAD_INPUT)
    if not counts or min(counts) < 1 or args.n < args.fingers or args.repeat < 1:
        fail(SCRIPT, "--workers >= 1, --n >= --fingers, --repeat >= 1", BAD_INPUT)
    canonical = (args.fingers, counts) == (4, [1, 2])  # any n: the table names it (n = 1000, or the largest
    out = output_dir(SCRIPT, args.out, RESULTS, canonical,  # instance taking >= 20 s in one process)
                     f"--fingers {args.fingers} --workers {args.workers}")

    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from bench_search import MESH_FILE, build

    from rexfs.data import ycb_meshes
    from rexfs.search import solve

    problem = build(("mesh", args.n, args.fingers), ycb_meshes() / MESH_FILE)
    load0 = os.getloadavg()
    one, runs = [], {w: [] for w in counts}
    for k in range(args.repeat):  # rounds: every setting once per round, so that a slow spell of the
        c0, s0, t0 = cpu_self(), steal(), time.perf_counter()  # shared machine hits one round, not one setting
        ref = solve(problem, "fast")
        one.append((time.perf_counter() - t0, cpu_self() - c0, steal() - s0))
        print(f"round {k + 1}, one process: {ref.status} rho={ref.rho:.6g} {list(ref.contacts)} {one[-1][0]:.1f} s",
              flush=True)
        for w in counts if k % 2 == 0 else counts[::-1]:  # every other round reversed: a drift of the
            r = on_cluster(problem, w)  # machine's speed during a round favours no setting
            runs[w].append(r)
            print(f"round {k + 1}, {w} workers: {r['res'].status} {r['wall']:.1f} s, "
                  f"{r['res'].counters['dask_units']} units", flush=True)
            check(r["res"], ref, problem, f"{w} workers")
    base_runs = [r["wall"] for r in runs[counts[0]]]
    rows = [("one process (no Dask)", [w for w, _, _ in one], statistics.median(c for _, c, _ in one),
             statistics.median(s for _, _, s in one), ref, "")]
    for w in counts:
        last = runs[w][-1]
        rows.append((f"{w} Dask worker{'s' * (w > 1)}", [r["wall"] for r in runs[w]],
                     statistics.median(r["cpu"] for r in runs[w]), statistics.median(r["steal"] for r in runs[w]),
                     last["res"],
                     f"{last['res'].counters['dask_units']} units; CPU s {last['split']}"))
    kill = on_cluster(problem, counts[-1], args.kill_after)
    if not kill["killed"]:
        fail(SCRIPT, f"the kill run ended before a worker was killed ({kill['wall']:.1f} s): lower --kill-after")
    check(kill["res"], ref, problem, "kill run")
    print(f"kill run: worker killed at {kill['killed']['at']:.1f} s, {kill['wall']:.1f} s", flush=True)
    rows.append((f"{counts[-1]} workers, one SIGKILLed at {kill['killed']['at']:.1f} s", [kill["wall"]], kill["cpu"],
                 kill["steal"], kill["res"],
                 f"{kill['res'].counters['dask_units']} units; CPU s {kill['split']} (the survivors)"))
    load1 = os.getloadavg()

    def speedup(walls: list) -> float:  # the median of the rounds' ratios (a single run: against the median)
        if len(walls) == len(base_runs):
            return statistics.median(b / w for b, w in zip(base_runs, walls))
        return statistics.median(base_runs) / statistics.median(walls)

    md = [f"# One search across Dask workers ({SCRIPT})", "",
          f"YCB mustard bottle, n = {args.n} uniform samples, {args.fingers} fingers, mu = 0.5 (the instance of "
          f"scripts/bench_search.py); C(n, m) = {problem.combinations:.4g} combinations. Local Dask cluster: one "
          "thread per worker process, the driver (warm start, dealing, merging) in the calling process.", "",
          f"Machine: {platform.machine()}, {os.cpu_count()} cores; load average {load0[0]:.1f} before, "
          f"{load1[0]:.1f} after (1-minute): the machine was shared, so wall times are noisy; CPU s (driver + "
          f"workers) shows the work done, its split how evenly the workers shared it; steal (s) is the CPU "
          f"time the hypervisor gave other guests during the run (both cores, /proc/stat). Dask workers run numpy's "
          f"BLAS on one thread (Dask's default), the one-process search on all cores. {args.repeat} round(s): "
          "each round runs every setting once (the one-process search first, then the worker counts in "
          "table order, reversed every other round), so that a slow spell of the machine falls on one round "
          "rather than on one setting. Wall and CPU: medians over the rounds; speed-up: the median "
          "of the rounds' ratios (the kill run, once: against the median).", "",
          "| run | wall (s) | runs (s) | speed-up vs " + f"{counts[0]} worker{'s' * (counts[0] > 1)}" +
          " | CPU (s) | steal (s) | status | rho | contacts | tuples | notes |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for label, walls, cpu, stolen, res, note in rows:
        md.append(f"| {label} | {statistics.median(walls):.2f} | {', '.join(f'{w:.1f}' for w in walls)} | "
                  f"{speedup(walls):.2f}x | {cpu:.1f} | {stolen:.1f} | {res.status} | {res.rho:.10g} | "
                  f"{' '.join(map(str, res.contacts))} | {res.counters.get('tuples')} | {note} |")
    md += ["", "Every row: the same status, rho (to 1e-9) and contacts as the one-process search, and a "
           "certificate accepted by rexfs.search.verify (the code behind `rexfs verify`).", "",
           f"Command: `python scripts/bench_dask_search.py {' '.join(sys.argv[1:] if argv is None else argv)}`"]
    out.mkdir(parents=True, exist_ok=True)
    name = "dask_search.md" if args.n == README_N else f"dask_search_n{args.n}.md"
    (out / name).write_text("\n".join(md) + "\n")
    print(out / name)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
