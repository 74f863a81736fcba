"""rexfs against the off-the-shelf approach: the grasp problem handed to a MIP solver as the
mixed-integer SOCP a user would write, timed side by side with the certified search.

The model, built from a rexfs :class:`~rexfs.problem.grasp_problem.GraspProblem` (point contacts; its
grasp map ``W_i`` and local frames, :mod:`rexfs.problem.grasp_map`), over every candidate i and
every vertex w_j of W_R::

    min rho  s.t.  sum_i z_i = m,  z_i in {0, 1},
                   sum_i W_i c_ij = -w_j                  (balance, eq. 2, every vertex)
                   c_ij in the friction cone of i         (eq. 3: ||c_t|| <= mu_i c_n)
                   ||c_ij[:d]|| <= rho,  ||c_ij[:d]|| <= M z_i

with ``c_ij`` the local contact force (``|f| = ||c||``, the frames are orthonormal). Two forms:

* ``soc``: exactly the above (in 2D the cone is the two linear inequalities ``|c_t| <= mu c_n``, in
  3D a second-order cone). Its optimum is rexfs's rho* (REFS eq. 5): any feasible point uses m
  contacts, at each vertex with forces in their cones of norm <= rho, so rho >= Subproblem 1 of
  that combination >= rho*; and the optimal combination with its optimal forces (norms <= rho*
  <= M) is feasible with rho = rho*.
* ``linear``: the linearized big-M form a user writes for a MILP solver: forces ``f = V_i u``,
  ``u >= 0`` on the edges of the *inscribed* L-gon pyramid and the box ``|f_k| <= rho / sqrt(d)``,
  ``|f_k| <= (M / sqrt(d)) z_i``. Both lie inside the exact sets, so it optimizes an inner problem:
  the Modified Relaxed Problem of REFS section IV-C over every combination, whose optimum is
  rexfs's ``modified`` method and is >= rho* (in 2D the cone is exact and only the box is inner).

The big-M: any feasible combination's value bounds the optimum from above, so M = that value is
sound (the optimum's forces have norm <= rho* <= M; a smaller M could cut it off). We take the
combination rexfs returns, evaluated in each form (Subproblem 1 for ``soc``, the Linearized
Subproblem 1 for ``linear``): the tightest M a feasible combination gives, a favour to the MIP.

Solvers: SCIP (pyscipopt, one thread, its default settings) on every instance; Gurobi (gurobipy,
``Threads = 1``) where the model fits its size-limited licence (at most 2000 variables and 2000
linear constraints, 200 variables with quadratic terms: a larger model is reported "too large"
without being sent). Each solve stops at ``--time-limit``. rexfs: ``solve(problem, "fast")`` (the
certified optimum) and ``solve(problem, "modified", deadline=...)`` (the inner problem's optimum).

Checks (a failure exits 1 and writes no table): every solver's dual bound <= its form's optimum
<= its incumbent (the rexfs value, to 1e-5 relative; the linear form against ``modified`` where
that finished, else rho*); where a solver proves optimality, its value equals the rexfs one to
1e-5 and Subproblem 1 (or its linearization) of the combination it picked equals its value.

    python scripts/bench_misocp.py --out results          # the committed table (--time-limit 60)
    python scripts/bench_misocp.py --time-limit 10        # a quick look, into a temporary folder

Writes ``bench_misocp.md`` (scripts/_outputs.py). Times are wall-clock seconds of the solve (the
model's build is a separate column).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from _outputs import RESULTS, fail, output_dir

from rexfs.io import write_text_atomic

SCRIPT = "bench_misocp.py"
ROOT = Path(__file__).resolve().parents[1]
DEFAULT_LIMIT = 60.0
AGREE = 1e-5  # relative agreement of two optima (solver tolerances are ~1e-6 to 1e-9)
GUROBI_LIMITS = {"variables": 2000, "rows": 2000, "quadratic variables": 200}  # the size-limited licence
FORMS = ("soc", "linear")


# ---- the model ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MixedIntegerModel:
    """``min x[0] (= rho)`` over ``x`` with ``lower <= x <= upper``, ``x[binaries]`` in {0, 1},
    ``A_eq x = b_eq``, ``A_ub x <= 0`` and, per cone ``(t, a, xs)``, ``||x[xs]|| <= a x[t]`` (x[t] >= 0).
    ``contacts``: the z columns (candidate i is column ``contacts[i]``)."""

    form: str
    lower: np.ndarray
    upper: np.ndarray
    binaries: np.ndarray
    A_eq: sp.csr_matrix
    b_eq: np.ndarray
    A_ub: sp.csr_matrix
    cones: list
    contacts: np.ndarray
    big_m: float

    @property
    def variables(self) -> int:
        return len(self.lower)

    @property
    def rows(self) -> int:
        return self.A_eq.shape[0] + self.A_ub.shape[0] + len(self.cones)

    @property
    def quadratic_variables(self) -> int:
        return len({v for t, _, xs in self.cones for v in (t, *xs)})


def misocp(problem, form: str, big_m: float) -> MixedIntegerModel:
    """The model of the module docstring for ``problem`` (point contacts) in ``form``, big-M ``big_m``."""
    if problem.contact.kind != "point":
        raise ValueError(f"the MISOCP is written for point contacts, not {problem.contact.kind!r}")
    g = problem.data
    n, m, d, D = problem.candidates.n, problem.fingers, problem.dim, g.D
    V = problem.wrench_set.vertices
    l = len(V)
    if form == "soc":
        blocks, k = g.blocks, d  # c = local force (c_n, c_t...)
    elif form == "linear":
        blocks, edges = g.generator_blocks("inscribed")  # u >= 0 on the inscribed pyramid's edges
        k = blocks.shape[2]
    else:
        raise ValueError(form)
    nv = 1 + n + n * l * k
    z = 1 + np.arange(n)
    c = (1 + n + np.arange(n * l * k)).reshape(n, l, k)
    lower = np.full(nv, -np.inf) if form == "soc" else np.zeros(nv)
    lower[: 1 + n] = 0.0
    if form == "soc":
        lower[c[:, :, 0]] = 0.0  # c_n >= 0 (the cone implies it; stated for the solvers' bounds)
    upper = np.full(nv, np.inf)
    upper[z] = 1.0
    eq = [(0, z, np.ones(n))]  # sum z = m
    for j in range(l):  # sum_i W_i c_ij = -w_j, D rows per vertex
        for r in range(D):
            eq.append((1 + j * D + r, c[:, j, :].ravel(), blocks[:, r, :].ravel()))
    A_eq = _csr(eq, 1 + l * D, nv)
    b_eq = np.concatenate([[m], -V.ravel()])
    ub, cones, row = [], [], 0
    if form == "soc":
        mu = problem.candidates.mu
        for i in range(n):
            for j in range(l):
                force = tuple(c[i, j])
                cones += [(0, 1.0, force), (int(z[i]), big_m, force)]
                if d == 3:
                    cones.append((int(c[i, j, 0]), float(mu[i]), force[1:]))
                else:  # |c_t| <= mu c_n
                    for s in (1.0, -1.0):
                        ub.append((row, [c[i, j, 1], c[i, j, 0]], [s, -mu[i]]))
                        row += 1
    else:
        box = 1 / math.sqrt(d)
        for i in range(n):
            for j in range(l):
                for a in range(d):
                    for s in (1.0, -1.0):  # s f_a <= rho / sqrt(d) and <= (M / sqrt(d)) z_i
                        coef = s * edges[i, a]
                        ub.append((row, [*c[i, j], 0], [*coef, -box]))
                        ub.append((row + 1, [*c[i, j], z[i]], [*coef, -box * big_m]))
                        row += 2
    A_ub = _csr(ub, row, nv)
    return MixedIntegerModel(form, lower, upper, z, A_eq, b_eq, A_ub, cones, z, big_m)


def _csr(entries, rows: int, cols: int) -> sp.csr_matrix:
    r = np.concatenate([np.full(len(cs), i) for i, cs, _ in entries]) if entries else np.zeros(0, int)
    cc = np.concatenate([np.asarray(cs, int) for _, cs, _ in entries]) if entries else np.zeros(0, int)
    v = np.concatenate([np.asarray(vs, float) for _, _, vs in entries]) if entries else np.zeros(0)
    A = sp.csr_matrix((v, (r, cc)), shape=(rows, cols))
    A.eliminate_zeros()
    return A


# ---- the solvers ----------------------------------------------------------------------------------

@dataclass
class MipOutcome:
    status: str  # optimal | timeout | too large | <the solver's word>
    value: float | None  # the incumbent's objective
    bound: float | None  # the proved lower bound
    seconds: float | None
    build_seconds: float
    contacts: tuple = ()

    @property
    def gap(self) -> float | None:
        if self.value is None or self.bound is None or self.value <= 0:
            return None
        return max(0.0, (self.value - self.bound) / self.value)


def _rows(A: sp.csr_matrix):
    for i in range(A.shape[0]):
        lo, hi = A.indptr[i], A.indptr[i + 1]
        yield A.indices[lo:hi], A.data[lo:hi]


def solve_scip(model: MixedIntegerModel, time_limit: float) -> MipOutcome:
    """The model in pyscipopt: linear rows, and each cone as ``sum x^2 <= (a t)^2`` with ``t >= 0``
    (SCIP recognizes the second-order cone)."""
    from pyscipopt import Model, quicksum

    t0 = time.perf_counter()
    s = Model()
    s.hideOutput()
    s.setParam("limits/time", time_limit)
    x = [s.addVar(vtype="B" if j in set(model.binaries.tolist()) else "C",
                  lb=None if not np.isfinite(lo) else float(lo), ub=None if not np.isfinite(hi) else float(hi))
         for j, (lo, hi) in enumerate(zip(model.lower, model.upper))]
    for (cols, vals), b in zip(_rows(model.A_eq), model.b_eq):
        s.addCons(quicksum(float(v) * x[c] for c, v in zip(cols, vals)) == float(b))
    for cols, vals in _rows(model.A_ub):
        s.addCons(quicksum(float(v) * x[c] for c, v in zip(cols, vals)) <= 0)
    for t, a, xs in model.cones:
        s.addCons(quicksum(x[v] * x[v] for v in xs) <= (a * a) * x[t] * x[t])
    s.setObjective(x[0], "minimize")
    build = time.perf_counter() - t0
    s.optimize()
    status = {"optimal": "optimal", "timelimit": "timeout"}.get(s.getStatus(), s.getStatus())
    has = s.getNSols() > 0
    value = s.getObjVal() if has else None
    contacts = tuple(i for i, j in enumerate(model.contacts) if has and s.getVal(x[j]) > 0.5)
    bound = s.getDualbound()
    bound = bound if abs(bound) < s.infinity() else None  # no bound yet (the root LP unsolved)
    return MipOutcome(status, value, bound, s.getSolvingTime(), build, contacts)


def gurobi_fits(model: MixedIntegerModel) -> bool:
    """Whether the model is within the size-limited licence (:data:`GUROBI_LIMITS`)."""
    lin_rows = model.A_eq.shape[0] + model.A_ub.shape[0]
    return (model.variables <= GUROBI_LIMITS["variables"] and lin_rows <= GUROBI_LIMITS["rows"]
            and model.quadratic_variables <= GUROBI_LIMITS["quadratic variables"])


def solve_gurobi(model: MixedIntegerModel, time_limit: float) -> MipOutcome:
    """The model in gurobipy (matrix API; each cone ``x'x <= (a t)^2``, t >= 0: Gurobi's SOC)."""
    if not gurobi_fits(model):
        return MipOutcome("too large", None, None, None, 0.0)
    import gurobipy as gp
    from gurobipy import GRB

    t0 = time.perf_counter()
    env = gp.Env(params={"OutputFlag": 0})
    g = gp.Model(env=env)
    g.Params.TimeLimit, g.Params.Threads = time_limit, 1
    vtype = np.full(model.variables, GRB.CONTINUOUS)
    vtype[model.binaries] = GRB.BINARY
    x = g.addMVar(model.variables, lb=model.lower, ub=model.upper, vtype=vtype)
    g.addMConstr(model.A_eq, x, "=", model.b_eq)
    if model.A_ub.shape[0]:
        g.addMConstr(model.A_ub, x, "<", np.zeros(model.A_ub.shape[0]))
    for t, a, xs in model.cones:
        xs = list(xs)
        g.addConstr(x[xs] @ x[xs] <= (a * a) * x[t] * x[t])
    g.setObjective(x[0], GRB.MINIMIZE)
    build = time.perf_counter() - t0
    g.optimize()
    status = {GRB.OPTIMAL: "optimal", GRB.TIME_LIMIT: "timeout"}.get(g.Status, f"status {g.Status}")
    has = g.SolCount > 0
    z = x.X[model.contacts] if has else None
    contacts = tuple(int(i) for i in np.flatnonzero(z > 0.5)) if has else ()
    out = MipOutcome(status, g.ObjVal if has else None, g.ObjBound, g.Runtime, build, contacts)
    g.dispose()
    env.dispose()
    return out


SOLVERS = {"SCIP": solve_scip, "Gurobi": solve_gurobi}


# ---- the instances --------------------------------------------------------------------------------

def tiny_problem():
    """A 2D instance small enough for Gurobi's licence: every 6th candidate of the 2D case
    (``configs/example_case1.toml``, n = 10) and 4 of its 16 W_R vertices (cos/sin of the gravity
    direction spread), 3 fingers."""
    from dataclasses import replace

    from rexfs import load_problem
    from rexfs import wrench_set as ws

    p = load_problem(ROOT / "configs" / "example_case1.toml")
    W = p.wrench_set
    return replace(p, candidates=p.candidates.subset(np.arange(0, p.candidates.n, 6)),
                   wrench_set=ws.from_vertices(W.vertices[::4], W.origin, "every 4th vertex of " + W.description),
                   name="case1 tiny")


def prism_problem(cells, fingers: int):
    from rexfs.config.search import parse_config

    doc = {"name": "prism", "object": {"type": "paper_prism"}, "sampling": {"cells": list(cells)},
           "task": {"type": "paper_box"}, "grasp": {"fingers": fingers, "mu": 0.3}}
    return parse_config(doc, source=SCRIPT, base_dir=ROOT).problem


def case1_problem():
    from rexfs import load_problem

    return load_problem(ROOT / "configs" / "example_case1.toml")


INSTANCES = [  # (label, builder)
    ("2D case tiny (n = 10, l = 4, m = 3)", tiny_problem),
    ("2D case (n = 56, l = 16, m = 3)", case1_problem),
    ("prism n = 36 (m = 3)", lambda: prism_problem((4, 2), 3)),
    ("prism n = 66 (m = 3)", lambda: prism_problem((6, 2), 3)),
    ("prism n = 105 (m = 3)", lambda: prism_problem((7, 3), 3)),
    ("prism n = 36 (m = 4)", lambda: prism_problem((4, 2), 4)),
]


# ---- rexfs and the comparison ---------------------------------------------------------------------

def linearized_value(problem, contacts) -> float:
    """The Linearized Subproblem 1 (section IV-C) of ``contacts``, in the problem's units."""
    from rexfs.problem.scaling import UnitScaling
    from rexfs.search.subproblems import RelaxedLP, linearized_subproblem1

    s = UnitScaling.of(problem)
    inner = s.problem(problem)
    lp = RelaxedLP(inner.data, inner.fingers, modified=True)
    return linearized_subproblem1(lp, np.asarray(sorted(contacts)), inner.wrench_set.vertices).value * s.force


def form_value(problem, form: str, contacts) -> float:
    """The form's value of one combination: Subproblem 1 (soc) or its linearization (linear)."""
    from rexfs import evaluate

    return evaluate(problem, list(contacts), total=False).rho if form == "soc" else linearized_value(problem, contacts)


def rexfs_runs(problem, time_limit: float) -> dict:
    from rexfs import solve

    t = time.perf_counter()
    fast = solve(problem, "fast")
    fast_s = time.perf_counter() - t
    t = time.perf_counter()
    mod = solve(problem, "modified", deadline=time.monotonic() + time_limit)
    mod_s = time.perf_counter() - t
    return {"fast": (fast, fast_s), "modified": (mod, mod_s)}


def check(label, form, solver, out: MipOutcome, reference: float, proved: bool, problem, bad: list) -> None:
    """The checks of the module docstring; ``reference``: the form's optimum (``proved``) or an upper
    bound of it (``modified`` stopped early)."""
    tol = AGREE * max(reference, 1e-12)
    name = f"{label} {form} {solver}"
    if out.bound is not None and out.bound > reference + tol:
        bad.append(f"{name}: dual bound {out.bound:.9g} above the optimum {reference:.9g}")
    if out.value is not None and proved and out.value < reference - tol:
        bad.append(f"{name}: value {out.value:.9g} below the optimum {reference:.9g}")
    if out.status == "optimal":
        if proved and abs(out.value - reference) > tol:
            bad.append(f"{name}: optimal {out.value:.9g} != rexfs {reference:.9g}")
        own = form_value(problem, form, out.contacts) if len(out.contacts) == problem.fingers else math.nan
        if not abs(own - out.value) <= tol:
            bad.append(f"{name}: its contacts {out.contacts} need {own:.9g}, not {out.value:.9g}")


def _fmt(x, spec=".6g"):
    return "-" if x is None else format(x, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="output folder (default: a new temporary folder)")
    ap.add_argument("--time-limit", type=float, default=DEFAULT_LIMIT, help="seconds per solver and form")
    ap.add_argument("--instances", type=int, default=len(INSTANCES), help="only the first N instances")
    args = ap.parse_args(argv)
    canonical = args.time_limit == DEFAULT_LIMIT and args.instances == len(INSTANCES)
    out = output_dir(SCRIPT, args.out, RESULTS, canonical,
                     settings=f"--time-limit {args.time_limit:g} --instances {args.instances}")
    rows, bad = [], []
    for label, build in INSTANCES[: args.instances]:
        problem = build()
        runs = rexfs_runs(problem, args.time_limit)
        fast, fast_s = runs["fast"]
        mod, mod_s = runs["modified"]
        if fast.status != "optimal":
            fail(SCRIPT, f"{label}: rexfs fast ended {fast.status}")
        mod_done = mod.status == "optimal"
        print(f"{label}: rexfs {fast.rho:.6g} {fast.contacts} ({fast_s:.3g} s); modified {mod.status} "
              f"{_fmt(mod.rho)} ({mod_s:.3g} s)", file=sys.stderr, flush=True)
        ref = {"soc": (fast.rho, True, "fast", fast_s, fast.contacts),
               "linear": (mod.rho if mod.rho is not None else math.inf, mod_done, "modified", mod_s,
                          mod.contacts)}
        for form in FORMS:
            value, proved, method, secs, contacts = ref[form]
            big_m = form_value(problem, form, fast.contacts)
            model = misocp(problem, form, big_m)
            size = f"{model.variables} / {model.rows}"
            rows.append((label, form, size, f"rexfs `{method}`", mod.status if form == "linear" else "optimal",
                         value if np.isfinite(value) else None, None, None, secs, None, contacts))
            for solver, run in SOLVERS.items():
                res = run(model, args.time_limit)
                print(f"  {form} {solver}: {res.status} {_fmt(res.value)} bound {_fmt(res.bound)} "
                      f"({_fmt(res.seconds, '.3g')} s, build {res.build_seconds:.3g} s)", file=sys.stderr, flush=True)
                if res.status not in ("optimal", "timeout", "too large"):
                    bad.append(f"{label} {form} {solver}: status {res.status}")
                reference = value if form == "linear" else fast.rho
                if form == "soc" or np.isfinite(reference):
                    check(label, form, solver, res, reference, proved, problem, bad)
                if form == "linear" and res.value is not None and res.value < fast.rho * (1 - AGREE):
                    bad.append(f"{label} linear {solver}: {res.value:.9g} below rho* {fast.rho:.9g} (an inner problem)")
                rows.append((label, form, size, solver, res.status, res.value, res.bound, res.gap, res.seconds,
                             res.build_seconds, res.contacts))
    if bad:
        fail(SCRIPT, "; ".join(bad))
    md = ["# rexfs against the mixed-integer SOCP a user would write", "",
          f"`python scripts/bench_misocp.py --time-limit {args.time_limit:g}` (per solver and form: a "
          f"{args.time_limit:g} s limit), "
          f"{platform.node()}, {platform.processor() or platform.machine()}, measured under load (the machine's 2 "
          "cores shared by several sessions: times are indicative, ratios of an order of magnitude or more are "
          "not noise). The model and the two forms: the docstring of `scripts/bench_misocp.py`. `soc`: the exact "
          "problem, its optimum is rexfs's rho*; `linear`: the inner (inscribed-cone, box-norm) problem, its "
          "optimum is rexfs's `modified` search (REFS section IV-C), >= rho*. Big-M: the value of rexfs's "
          f"combination in each form (sound: an upper bound of the optimum). SCIP {_scip_version()} (one "
          f"thread), Gurobi {_gurobi_version()} (size-limited licence: larger models "
          "'too large', not sent; `Threads = 1`).", "",
          "Checked: every dual bound <= the rexfs optimum of its form <= every incumbent (1e-5 relative); a "
          "proved optimum equals rexfs's and its contacts' own value.", "",
          "| instance | form | variables / constraints | solver | status | value | dual bound | gap | solve (s) "
          "| build (s) | contacts |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for label, form, size, solver, status, value, bound, gap, secs, build, contacts in rows:
        md.append(f"| {label} | {form} | {size} | {solver} | {status} | {_fmt(value)} | {_fmt(bound)} | "
                  f"{_fmt(gap, '.1%')} | {_fmt(secs, '.3g')} | {_fmt(build, '.3g')} | "
                  f"{', '.join(map(str, contacts)) or '-'} |")
    md += ["", "Summary (the exact `soc` form against rexfs `fast`; a solver stopped at the limit proved nothing "
           "better than its dual bound, so its ratio is a lower bound):", "",
            "| instance | rexfs `fast` (s) | SCIP `soc` | SCIP `linear` | SCIP `soc` / rexfs |", "|---|---|---|---|---|"]
    md += summary(rows, args.time_limit)
    write_text_atomic(out / "bench_misocp.md", "\n".join(md) + "\n")
    print(f"wrote {out / 'bench_misocp.md'}")
    return 0


def summary(rows, limit: float) -> list[str]:
    """One line per instance: rexfs's time, SCIP's outcome in each form, their ratio."""
    out = []
    for label in dict.fromkeys(r[0] for r in rows):
        get = {(r[1], r[3]): r for r in rows if r[0] == label}
        fast = get["soc", "rexfs `fast`"][8]

        def outcome(form):
            r = get[form, "SCIP"]
            if r[4] == "optimal":
                return f"optimal in {r[8]:.3g} s"
            found = f"gap {_fmt(r[7], '.1%')}" if r[5] is not None else "no incumbent"
            return f"{r[4]} at {r[8]:.3g} s ({found}, dual bound {_fmt(r[6], '.3g')})"

        soc = get["soc", "SCIP"]
        ratio = soc[8] / fast
        out.append(f"| {label} | {fast:.3g} | {outcome('soc')} | {outcome('linear')} | "
                   f"{'' if soc[4] == 'optimal' else '> '}{ratio:.0f}x |")
    return out


def _scip_version() -> str:
    import pyscipopt

    return pyscipopt.Model().version() if hasattr(pyscipopt.Model(), "version") else pyscipopt.__version__


def _gurobi_version() -> str:
    import gurobipy

    return ".".join(map(str, gurobipy.gurobi.version()))


if __name__ == "__main__":
    sys.exit(main())
