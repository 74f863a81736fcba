"""Fig. 10-12 analog of Dai-Majumdar-Tedrake: force-closure synthesis time and SDP calls against the
number of contacts (30-facet polyhedron) and the number of facets (4 contacts), plus a comparison
with gradient-based nonlinear optimization (scipy SLSQP) on the same constraint set.

Polyhedra: regular n-gonal bipyramids ("diamonds", :func:`rexfs.closure.shapes.bipyramid`, 2n facets),
shrink 0.2, mu = 0.5, nonlinear friction cones, eps = margin = 1e-2. Each instance runs with
``--seeds`` seeds (the SDP's randomization seed; SLSQP: that many random starts). "success" = the
independent check passed. Times are wall-clock on this machine (single process).

Writes closure_scaling.md, closure_scaling.csv and closure_scaling.png into ``--out`` (default: a new
temporary folder; ``results`` only with the committed study's settings, 5 seeds and no ``--quick``:
see scripts/_outputs.py).
Usage: python scripts/bench_closure.py --out results     # the committed results/closure_scaling.md
       python scripts/bench_closure.py --quick           # 3-4 contacts, 5-10 facets, 1 seed (a temporary folder)
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from rexfs.closure.shapes import PolyhedronSurface, SphereSurface, bipyramid
from rexfs.closure.synthesis import build_closure_program, independent_check, synthesize_closure
from rexfs.io import write_text_atomic
from rexfs.solvers.conic import PSDTriangle
from rexfs.spatial import skew
from _outputs import RESULTS, output_dir

SCRIPT = "bench_closure.py"
MU, SHRINK, EPS, MARGIN = 0.5, 0.2, 1e-2, 1e-2


def sdp_size(shape, m):
    lifted = build_closure_program(shape, m, MU, margin=MARGIN, eps=EPS)[0].lift()
    psd = [c.n for c in lifted.cones if isinstance(c, PSDTriangle)]
    return len(psd), max(psd)


def run_sdp(shape, m, seeds, **kw):
    rows = []
    for s in seeds:
        r = synthesize_closure(shape, m, MU, margin=MARGIN, eps=EPS, seed=s, **kw)
        rows.append((r.status, r.time, r.sdp_calls))
    return rows


def slsqp_polyhedron(P: PolyhedronSurface, m: int, seed: int, maxiter: int = 100):
    """SLSQP on eq. (8)-(11a), (15)-(17): variables x_i, f_i, c_i, d_i; zero objective."""
    rng = np.random.default_rng(seed)
    k = np.sqrt(1 + MU * MU)
    V, A, b = P.vertices, P.A_s, P.b_s

    def split(v):
        x = v[: 3 * m].reshape(m, 3)
        f = v[3 * m: 6 * m].reshape(m, 3)
        c = v[6 * m: 9 * m].reshape(m, 3)
        return x, f, c, v[9 * m:]

    def gram_min_eig(x):
        G = np.vstack([np.hstack([np.eye(3)] * m), np.hstack([skew(p) for p in x])])
        return np.linalg.eigvalsh(G @ G.T)[0]

    def eq(v):
        x, f, c, d = split(v)
        return np.concatenate([np.einsum("ij,ij->i", c, x) + d, (c * c).sum(1) - 1,
                               [-np.einsum("ij,ij->", c, f) - 1], f.sum(0), np.cross(x, f).sum(0)])

    def ineq(v):
        x, f, c, d = split(v)
        fn = -np.einsum("ij,ij->i", c, f)
        return np.concatenate([-(c @ V.T + d[:, None]).ravel(), (b[None, :] - x @ A.T).ravel(),
                               k * fn - np.sqrt((f * f).sum(1) + 1e-12) - MARGIN, [gram_min_eig(x) - EPS]])

    nv = 10 * m
    ix = lambda i: slice(3 * i, 3 * i + 3)  # noqa: E731
    jf = lambda i: slice(3 * m + 3 * i, 3 * m + 3 * i + 3)  # noqa: E731
    jc = lambda i: slice(6 * m + 3 * i, 6 * m + 3 * i + 3)  # noqa: E731
    jd = lambda i: 9 * m + i  # noqa: E731

    def eq_jac(v):
        x, f, c, d = split(v)
        J = np.zeros((2 * m + 7, nv))
        for i in range(m):
            J[i, ix(i)], J[i, jc(i)], J[i, jd(i)] = c[i], x[i], 1.0
            J[m + i, jc(i)] = 2 * c[i]
            J[2 * m, jc(i)], J[2 * m, jf(i)] = -f[i], -c[i]
            J[2 * m + 1: 2 * m + 4, jf(i)] = np.eye(3)
            J[2 * m + 4:, ix(i)], J[2 * m + 4:, jf(i)] = -skew(f[i]), skew(x[i])
        return J

    nV, nA = len(V), len(A)

    def ineq_jac(v):
        x, f, c, d = split(v)
        J = np.zeros((m * (nV + nA + 1) + 1, nv))
        for i in range(m):
            r = i * nV
            J[r: r + nV, jc(i)], J[r: r + nV, jd(i)] = -V, -1.0
            r = m * nV + i * nA
            J[r: r + nA, ix(i)] = -A
            r = m * (nV + nA) + i
            J[r, jc(i)] = -k * f[i]
            J[r, jf(i)] = -k * c[i] - f[i] / np.sqrt(f[i] @ f[i] + 1e-12)
        base, h = gram_min_eig(x), 1e-7  # the min eigenvalue row: forward differences in x only
        for j in range(3 * m):
            xp = x.ravel().copy()
            xp[j] += h
            J[-1, j] = (gram_min_eig(xp.reshape(m, 3)) - base) / h
        return J

    c0 = rng.normal(size=(m, 3))
    c0 /= np.linalg.norm(c0, axis=1, keepdims=True)
    x0 = rng.uniform(-1, 1, size=(m, 3))
    v0 = np.concatenate([x0.ravel(), rng.normal(size=3 * m) / m, c0.ravel(), -np.einsum("ij,ij->i", c0, x0)])
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = minimize(lambda v: 0.0, v0, jac=lambda v: np.zeros_like(v), method="SLSQP",
                       constraints=[{"type": "eq", "fun": eq, "jac": eq_jac},
                                    {"type": "ineq", "fun": ineq, "jac": ineq_jac}],
                       options={"maxiter": maxiter, "ftol": 1e-10})
    elapsed = time.perf_counter() - t0
    x, f, c, _ = split(sol.x)
    ok = False
    if np.all(np.isfinite(sol.x)):
        chk = independent_check(P, x, f, MU, solver_normals=c / np.linalg.norm(c, axis=1, keepdims=True))
        ok = chk["passed"]
    return ok, elapsed, bool(sol.success)


def med(a):
    return float(np.median(a)) if len(a) else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None, help="seeds per point (default 5; --quick: 1)")
    ap.add_argument("--quick", action="store_true", help="3-4 contacts, 5-10 facets, SLSQP at 3 contacts")
    ap.add_argument("--out", help="output folder (default: a new temporary folder)")
    args = ap.parse_args(argv)
    n_seeds = args.seeds or (1 if args.quick else 5)
    out = output_dir(SCRIPT, args.out, RESULTS, n_seeds == 5 and not args.quick,
                     f"--seeds {n_seeds}" + (" --quick" if args.quick else ""))
    seeds = list(range(n_seeds))
    contacts = range(3, 5) if args.quick else range(3, 11)
    facets = (5, 10) if args.quick else (5, 10, 15, 20, 25, 30)
    compare = (3,) if args.quick else (3, 4, 6)
    csv = ["experiment,shape,facets,contacts,method,seed_or_start,status,time_s,sdp_calls"]
    lines = ["# Force-closure synthesis scaling (Fig. 10-12 analog)", "",
             f"Regular n-gonal bipyramids (2n facets), shrink {SHRINK}, mu {MU}, nonlinear friction cones, "
             f"eps = margin = {EPS}; {len(seeds)} seeds per point (SDP randomization seed / SLSQP random start). "
             "Medians over *all* runs (successful or not); success = independent check passed. "
             "`psd blocks` / `max psd` = number and largest size of the PSD cones of the lifted SDP.", ""]
    t_all = time.perf_counter()

    # --- vs contacts (Fig. 10, 11)
    P30 = PolyhedronSurface(bipyramid(15), SHRINK)
    assert P30.n_facets == 30
    lines += ["## Against the number of contacts (30 facets)", "",
              "Randomized: Algorithm 1 with the randomization step, one run per seed. Deterministic: "
              "linearized at the last iterate (no seed; the second attempt of every `job = \"closure\"`).", "",
              "| contacts | success | median time (s) | median SDP calls | median time / SDP call (s) | psd blocks | max psd "
              "| deterministic: status, SDP calls, time (s) |",
              "|---:|---:|---:|---:|---:|---:|---:|---|"]
    by_m, det_m = {}, {}
    for m in contacts:
        rows = run_sdp(P30, m, seeds)
        for s, (st, t, n) in zip(seeds, rows):
            csv.append(f"contacts,bipyramid15,30,{m},sdp,{s},{st},{t:.4f},{n}")
        (dst, dt, dn), = run_sdp(P30, m, [0], randomize=False)
        csv.append(f"contacts,bipyramid15,30,{m},sdp_deterministic,,{dst},{dt:.4f},{dn}")
        det_m[m] = (dt, dn)
        nb, mx = sdp_size(P30, m)
        ok = sum(st == "feasible" for st, _, _ in rows)
        by_m[m] = (med([t for _, t, _ in rows]), med([n for _, _, n in rows]))
        per = med([t / n for _, t, n in rows])
        lines.append(f"| {m} | {ok}/{len(rows)} | {by_m[m][0]:.3f} | {by_m[m][1]:.0f} | {per:.4f} | {nb} | {mx} "
                     f"| {dst}, {dn}, {dt:.3f} |")
        print("contacts", m, by_m[m], flush=True)

    # --- vs facets (Fig. 12)
    lines += ["", "## Against the number of facets (4 contacts)", "",
              "| facets | success | median time (s) | median SDP calls | median time / SDP call (s) | psd blocks | max psd |",
              "|---:|---:|---:|---:|---:|---:|---:|"]
    by_f = {}
    for n in facets:
        P = PolyhedronSurface(bipyramid(n), SHRINK)
        rows = run_sdp(P, 4, seeds)
        for s, (st, t, k) in zip(seeds, rows):
            csv.append(f"facets,bipyramid{n},{P.n_facets},4,sdp,{s},{st},{t:.4f},{k}")
        nb, mx = sdp_size(P, 4)
        ok = sum(st == "feasible" for st, _, _ in rows)
        by_f[P.n_facets] = (med([t for _, t, _ in rows]), med([k for _, _, k in rows]))
        per = med([t / k for _, t, k in rows])
        lines.append(f"| {P.n_facets} | {ok}/{len(rows)} | {by_f[P.n_facets][0]:.3f} | {by_f[P.n_facets][1]:.0f} "
                     f"| {per:.4f} | {nb} | {mx} |")
        print("facets", P.n_facets, by_f[P.n_facets], flush=True)

    # --- SDP vs SLSQP
    lines += ["", "## Sequential SDP against SLSQP (30 facets, same constraint set)", "",
              "SLSQP: variables x_i, f_i, c_i, d_i; zero objective; equalities (15), c'c = 1, normalization, "
              "G f = 0; inequalities (16), (17), the nonlinear cone with the same margin, "
              "lambda_min(G G') >= eps; analytic Jacobians (the eigenvalue row by forward differences); "
              "random start x in [-1, 1]^3, c uniform on the sphere, d = -c'x, f ~ N(0, 1/m^2); maxiter 100. Success = the same "
              "independent check.", "",
              "| contacts | SDP success | SDP median time (s) | SLSQP success | SLSQP median time (s) | SLSQP reported success |",
              "|---:|---:|---:|---:|---:|---:|"]
    for m in compare:
        sdp = run_sdp(P30, m, seeds)
        nl = [slsqp_polyhedron(P30, m, s) for s in seeds]
        for s, (ok, t, rep) in zip(seeds, nl):
            csv.append(f"compare,bipyramid15,30,{m},slsqp,{s},{'feasible' if ok else ('claimed' if rep else 'failed')},{t:.4f},")
        lines.append(f"| {m} | {sum(st == 'feasible' for st, _, _ in sdp)}/{len(seeds)} | {med([t for _, t, _ in sdp]):.3f} "
                     f"| {sum(ok for ok, _, _ in nl)}/{len(seeds)} | {med([t for _, t, _ in nl]):.3f} "
                     f"| {sum(rep for _, _, rep in nl)}/{len(seeds)} |")
        print("compare", m, flush=True)

    # --- infeasibility proofs
    lines += ["", "## Infeasible instances", "",
              "| instance | SDP (force_balance_cuts) | SDP (plain, max_iter 5) | SLSQP (starts succeeding) |",
              "|---|---|---|---|"]
    for label, shape, m in (("sphere, 1 contact", SphereSurface(1.0), 1), ("30-facet, 1 contact", P30, 1),
                            ("30-facet, 2 contacts", P30, 2)):
        cut = synthesize_closure(shape, m, MU, margin=MARGIN, eps=EPS, force_balance_cuts=True, max_iter=5)
        plain = synthesize_closure(shape, m, MU, margin=MARGIN, eps=EPS, max_iter=5)
        nl = "n/a (sphere not wired)" if isinstance(shape, SphereSurface) else \
            f"{sum(slsqp_polyhedron(P30, m, s)[0] for s in seeds)}/{len(seeds)} (no proof possible)"
        lines.append(f"| {label} | {cut.status} ({cut.sdp_calls} SDP) | {plain.status} | {nl} |")
        csv.append(f"infeasible,{label.split(',')[0]},{getattr(shape, 'n_facets', '')},{m},sdp_cuts,0,{cut.status},{cut.time:.4f},{cut.sdp_calls}")
        csv.append(f"infeasible,{label.split(',')[0]},{getattr(shape, 'n_facets', '')},{m},sdp_plain,0,{plain.status},{plain.time:.4f},{plain.sdp_calls}")
    lines += ["", f"Total benchmark time: {time.perf_counter() - t_all:.0f} s."]

    write_text_atomic(out / "closure_scaling.csv", "\n".join(csv) + "\n")
    write_text_atomic(out / "closure_scaling.md", "\n".join(lines) + "\n")
    plot(by_m, by_f, out / "closure_scaling.png", det_m)
    print("\n".join(lines))
    print(f"wrote {out / 'closure_scaling.md'}")
    return 0


def plot(by_m, by_f, path, det_m=None):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 3.4))
    FigureCanvasAgg(fig)
    ax = fig.subplots(1, 3)
    ms = sorted(by_m)
    ax[0].plot(ms, [by_m[m][1] for m in ms], "o-", label="randomized (median)")
    ax[1].plot(ms, [by_m[m][0] for m in ms], "o-", label="randomized (median)")
    if det_m:
        ax[0].plot(ms, [det_m[m][1] for m in ms], "s--", label="deterministic")
        ax[1].plot(ms, [det_m[m][0] for m in ms], "s--", label="deterministic")
        ax[0].legend(fontsize=7)
    ax[0].set(xlabel="contacts (30 facets)", ylabel="median SDP calls", ylim=(0, None))
    ax[1].set(xlabel="contacts (30 facets)", ylabel="median time (s)", ylim=(0, None))
    fs = sorted(by_f)
    ax[2].plot(fs, [by_f[f][0] for f in fs], "o-", label="time (s)")
    ax2 = ax[2].twinx()
    ax2.plot(fs, [by_f[f][1] for f in fs], "s--", color="C1", label="SDP calls")
    ax[2].set(xlabel="facets (4 contacts)", ylabel="median time (s)", ylim=(0, None))
    ax2.set(ylabel="median SDP calls", ylim=(0, None))
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, format="png", dpi=110)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


if __name__ == "__main__":
    sys.exit(main())
