"""``job = "search"`` (the default): the certified search of one config, its plots and its polishing.

Writes ``result.json``, the resolved problem (``config.toml`` + ``candidates.csv``, see
:mod:`rexfs.problem.resolved`), ``certificate.json``, ``grasp.png`` (+ ``refined.png`` when polishing moved
the contacts) and, when the search finished, the interactive view (``scene.glb``, ``view.html``:
:mod:`rexfs.viz.scene`). ``SearchResult.save`` (:func:`save_result`) writes the same folder for a result of
:func:`rexfs.solve`, through the same :func:`write_run`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

from ..config.search import POSITION_BOUND, SECTIONS, RunConfig, SearchConfig, SearchSpec, config_echo, parse
from ..io import write_json_atomic, write_text_atomic
from ..problem.resolved import (CANDIDATES, CONFIG, load_resolved, problem_digest, resolved_document,
                              resolved_files)
from ..result import RESULT, JobRecord, draw, write_result
from ..search.result import RunWriter, SearchResult, register_writer
from ..status import IMPROVED, INFEASIBLE, INTERRUPTED, OPTIMAL, TIMEOUT
from .base import Job
from .force_bound import derive_force_bound


def options(spec: SearchSpec, *, method: str | None = None, top: int | None = None, dask=None) -> SearchSpec:
    return replace(spec, method=method, top=top, dask=dask)


def run(spec: SearchSpec, out_dir: Path, *, progress: bool = True, deadline: float | None = None,
        extra: dict | None = None) -> SearchRun:
    cfg = spec.config if progress else replace(spec.config, progress=False)  # config.toml records a silent run
    return run_search(cfg, out_dir, method=spec.method, quiet=not progress, top=spec.top, deadline=deadline,
                      extra=extra, dask=spec.dask)


def grasp_figure(problem, contacts, forces, rho, title, top=()):
    """The matplotlib ``Figure`` of ``grasp.png``: one grasp, or every grasp of the ranked ``top`` list
    (``{rank, rho, contacts}`` best first, the first being ``contacts``) when it holds more than one:
    one panel per rank, each with its forces at its worst vertex of W_R."""
    from ..search.common import evaluate
    from ..viz.plots import grasp_figure as one_grasp, top_grasps_figure

    outline, mesh = problem.drawing()
    if len(top) < 2:
        return one_grasp(problem.candidates, list(contacts), outline=outline, mesh=mesh, forces=forces, title=title,
                         rho=rho)
    ranked = [(list(contacts), forces, rho)] + [
        (sorted(t["contacts"]), evaluate(problem, t["contacts"], total=False).worst_forces, t["rho"]) for t in top[1:]]
    return top_grasps_figure(problem.candidates, ranked, outline=outline, mesh=mesh, title=title)


def write_plot(path: Path, problem, contacts, forces, rho, title, top=()) -> str | None:
    """Write ``grasp.png`` (:func:`grasp_figure`). Returns the error message when plotting failed (a plot
    never fails a run)."""
    from ..viz.plots import save_png

    _, err = draw(path, lambda p: save_png(grasp_figure(problem, contacts, forces, rho, title, top), p))
    return None if err is None else f"plot failed: {err}"


@dataclass(repr=False)
class SearchRun(JobRecord):
    """The result of a search job (:mod:`rexfs.result`): the search's :class:`~rexfs.search.result.SearchResult`
    (its contacts' points, normals and mu read from ``candidates``), the ``problem`` solved (sizes and
    digests), the certified ``margins`` (none when all are 0: :mod:`rexfs.problem.margins`), the config
    that ran, the polished grasp (``refined``) and the files written."""

    name: str
    search: SearchResult
    candidates: object
    problem: dict
    config: dict
    wall: float
    refined: dict | None = None
    margins: dict | None = None

    job = "search"

    @property
    def status(self) -> str:
        return self.search.status

    @property
    def message(self) -> str:
        return self.search.message

    @property
    def counters(self) -> dict:
        return self.search.counters

    @property
    def timings(self) -> dict:
        return {k: float(v) for k, v in {**self.search.timings, "wall": self.wall}.items()}

    def facts(self) -> dict:
        s = self.search
        return {"rho": "None" if s.rho is None else f"{s.rho:.4g} N", "contacts": [int(c) for c in s.contacts],
                "method": repr(s.method)}

    def to_dict(self) -> dict:
        return self.document({**self.search.search_fields(self.candidates), "problem": self.problem,
                              **({} if self.margins is None else {"margins": self.margins}), "config": self.config,
                              **({} if self.refined is None else {"refined": self.refined})})


def run_search(cfg: RunConfig, out_dir: Path, *, method: str | None = None, quiet: bool = False,
               top: int | None = None, deadline: float | None = None, extra: dict | None = None,
               dask=None) -> SearchRun:
    """Solve one config and write ``result.json`` (+ ``grasp.png``, ``certificate.json``) into ``out_dir``
    (a staged folder, see :func:`rexfs.io.staged_folder`). Past ``deadline`` or on a stop request the
    result is the search's anytime answer (status timeout / interrupted; no certificate, no polishing).
    A position tolerance's force bound that the config does not record is derived first
    (:func:`rexfs.jobs.force_bound.derive_force_bound`).
    ``dask``: a ``dask.distributed.Client`` to split the search across (its counters say how many workers)."""
    from ..search import solve
    from ..search.methods import check_method_optimal, check_method_top

    top = top or cfg.top
    method = method or cfg.method
    check_method_top(method, top, field="search.top")
    if cfg.margins.position_tolerance > 0:
        check_method_optimal(method, field="--method", why=POSITION_BOUND)
    # what runs is what config.toml records; the force bound's searches are not the run's wall time
    cfg = replace(derive_force_bound(cfg), top=top, method=method)
    t0 = time.perf_counter()
    problem = cfg.problem
    res = solve(problem, method, tol=cfg.tol, progress=cfg.progress and not quiet,
                criterion=cfg.criterion, top=top, deadline=deadline, jobs=cfg.jobs, dask=dask)
    return write_run(cfg, res, out_dir, t0=t0, extra=extra)


def search_record(cfg: RunConfig, res: SearchResult, digest: str, *, extra: dict | None = None,
                  wall: float = 0.0) -> SearchRun:
    """The :class:`SearchRun` of the search ``res`` of ``cfg`` before any file but the resolved problem is
    written (``files``: it and ``result.json``; the plots and the certificate are added as they are written);
    ``digest``: :func:`problem_digest` of the problem as read back from the run folder."""
    problem = cfg.problem
    info = {"dim": problem.dim, "candidates": problem.candidates.n, "candidates_source": problem.candidates.source,
            "fingers": problem.fingers,
            "contact_model": problem.contact.kind, "combinations": problem.combinations,
            "wrench_set": problem.wrench_set.to_dict(), "candidates_digest": problem.candidates.digest(),
            "digest": digest}
    return SearchRun(cfg.name, res, problem.candidates, info, config_echo(cfg), wall, run=extra,
                     files={"result": RESULT, "config": CONFIG, "candidates": CANDIDATES},
                     margins=None if cfg.margins.zero else cfg.margins.to_dict(problem))


def result_config(res: SearchResult, tol: float | None = None) -> RunConfig:
    """The :class:`RunConfig` whose run the search result ``res`` of :func:`rexfs.solve` is, what
    :func:`save_result` writes as ``config.toml``: its problem (as searched, margins already applied; W_R
    as its vertices, described ``"vertices"`` as ``config.toml`` rebuilds it), its method, ranking depth
    (``len(top)``) and criterion, and ``tol``, the tol given to solve (None: solve's default). The config
    echo of ``result.json`` is the resolved document itself."""
    from ..problem.wrench_set import WrenchSet
    from ..search.common import DEFAULT_TOL

    W = res.problem.wrench_set
    problem = replace(res.problem, wrench_set=WrenchSet(W.vertices, W.origin))
    cfg = RunConfig(problem.name, "search", problem, method=res.method, top=max(1, len(res.extra.get("top", ()))),
                    tol=DEFAULT_TOL if tol is None else float(tol), criterion=res.extra.get("criterion", "max"),
                    progress=False, nominal=problem)
    return replace(cfg, raw=resolved_document(cfg))


def _solve_wall(res: SearchResult) -> float:
    """The wall time (s) of a :func:`rexfs.solve` run: the search's ``total``."""
    return float(res.timings.get("total", sum(res.timings.values())))


def save_result(res: SearchResult, out_dir: Path, *, tol: float | None = None) -> SearchRun:
    """``SearchResult.save``: the run folder of :func:`rexfs.solve`'s result ``res`` (:func:`result_config`),
    written by :func:`write_run` as ``rexfs run`` writes it."""
    return write_run(result_config(res, tol), res, out_dir, wall=_solve_wall(res))


def unwritten_record(res: SearchResult) -> SearchRun:
    """``SearchResult.to_dict`` before any save: the record :func:`save_result` would write, less the
    ``files`` (known once written), its digest that of the problem as the folder would read it back."""
    cfg = result_config(res)
    record = search_record(cfg, res, resolved_digest(cfg), wall=_solve_wall(res))
    record.files = {}
    return record


def resolved_digest(cfg: RunConfig) -> str:
    """:func:`problem_digest` of ``cfg``'s problem as a run folder's ``config.toml`` + ``candidates.csv`` read
    back give it (:func:`write_run` states it), through a temporary folder."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for fname, text in resolved_files(cfg).items():
            write_text_atomic(Path(tmp) / fname, text)
        return problem_digest(load_resolved(tmp).problem)


def plot_result(res: SearchResult, path: Path | None = None):
    """``SearchResult.plot``: the ``grasp.png`` Figure of :func:`rexfs.solve`'s result ``res``
    (:func:`grasp_figure`, titled as ``rexfs run`` titles it), written to ``path`` unless None."""
    from ..viz.plots import save_png

    p = res.problem
    fig = grasp_figure(p, res.contacts, res.evaluation.worst_forces, res.rho,
                       f"{p.name}: {p.fingers} fingers, {res.method}", res.extra.get("top", ()))
    if path is not None:
        save_png(fig, path)
    return fig


def write_run(cfg: RunConfig, res: SearchResult, out_dir: Path, *, t0: float | None = None,
              wall: float | None = None, extra: dict | None = None) -> SearchRun:
    """Write the run folder of the search ``res`` of ``cfg`` into ``out_dir``, what ``rexfs run`` writes:
    the resolved problem (``config.toml``, ``candidates.csv``), ``grasp.png`` (+ ``gap.png``, ``refined.png``,
    the view), ``certificate.json``, ``physics.json``, then ``result.json``, last. ``wall`` (s): the run's
    wall time (default: since ``t0``, a ``time.perf_counter()`` value)."""
    problem = cfg.problem
    out_dir.mkdir(parents=True, exist_ok=True)
    # the resolved problem, for rexfs verify and reruns; the digest is of the problem as re-read
    for fname, text in resolved_files(cfg).items():
        write_text_atomic(out_dir / fname, text)
    result = search_record(cfg, res, problem_digest(load_resolved(out_dir).problem), extra=extra)
    if cfg.plot and res.evaluation is not None:
        err = write_plot(out_dir / "grasp.png", problem, res.contacts, res.evaluation.worst_forces, res.rho,
                         f"{cfg.name}: {problem.fingers} fingers, {res.method}", res.extra.get("top", ()))
        if err:
            result.plot_error = err
        else:
            result.files["plot"] = "grasp.png"
    if cfg.plot and res.extra.get("trace"):
        from ..viz.plots import plot_gap

        files, _ = draw(out_dir / "gap.png", lambda p: plot_gap(
            p, res.extra["trace"], title=f"{cfg.name}: {problem.fingers} fingers, {res.method}: anytime gap"))
        if files:
            result.files["gap_plot"] = "gap.png"
    if cfg.refine and res.evaluation is not None and res.status not in (TIMEOUT, INTERRUPTED):
        _refine(cfg, problem, res, out_dir, result)
    if cfg.plot and res.status not in (TIMEOUT, INTERRUPTED):  # an anytime result keeps its layout
        from ..viz.scene import add_view, search_scene

        add_view(result, out_dir, lambda doc: search_scene(doc, problem, *problem.drawing()))
    if res.certificate is not None:
        write_json_atomic(out_dir / "certificate.json", res.certificate)
        result.files["certificate"] = "certificate.json"
    if cfg.physics and res.status == OPTIMAL:
        _simulate(cfg, problem, res, out_dir, result)
    result.wall = time.perf_counter() - t0 if wall is None else wall
    return write_result(result, out_dir)  # last: a result never points at missing files


def _refine(cfg: RunConfig, problem, res, out_dir: Path, result: SearchRun) -> None:
    """Polish the optimum on its faces (``result.refined``) and plot it when the contacts moved."""
    from ..problem.candidates import Candidates
    from ..refine.polish import polish
    from ..search.common import evaluate

    pr = polish(problem, res.contacts, **cfg.refine)
    result.refined = pr.to_dict()
    if cfg.plot and pr.status == IMPROVED:
        from ..viz.plots import plot_polished

        c = problem.candidates
        idx = list(pr.contacts)
        moved = Candidates(pr.points, c.normals[idx], c.mu[idx], orientation="outward")
        ev = evaluate(replace(problem, candidates=moved, fingers=len(idx)), range(len(idx)), total=False)
        outline, mesh = problem.drawing()
        files, _ = draw(out_dir / "refined.png", lambda p: plot_polished(
            p, c, idx, pr.points, ev.worst_forces, pr.rho, rho_discrete=pr.rho_discrete, outline=outline,
            mesh=mesh, title=f"{cfg.name}: polished on the faces"))
        if files:
            result.files["refined_plot"] = "refined.png"


def _simulate(cfg: RunConfig, problem, res, out_dir: Path, result: SearchRun) -> None:
    """``[validate] physics``: the optimum simulated in MuJoCo (:mod:`rexfs.physics`): ``physics.json``
    and ``physics.png`` beside ``result.json``."""
    from ..physics.check import check, write_physics

    t0 = time.perf_counter()
    mesh = problem.drawing()[1]
    run = write_physics(out_dir, cfg.name, check(problem, res.contacts, nominal=cfg.nominal, margins=cfg.margins,
                                                 mesh=mesh),
                        {"folder": "this search run", "digest": result.problem["digest"],
                         "object": "the config's object" if mesh is not None else "none (tangent pads)"}, t0,
                        plot_file=cfg.plot)
    result.files.update({"physics": "physics.json", **({"physics_plot": "physics.png"} if "plot" in run.files
                                                       else {})})


def summary(doc: dict) -> str:
    rho = "-" if doc["rho"] is None else f"{doc['rho']:.6g}"
    more = ""
    if doc["status"] in (TIMEOUT, INTERRUPTED):
        lb, gap = doc.get("lower_bound"), doc.get("gap")
        more = f" lower_bound={lb:.6g}" + ("" if gap is None else f" gap={gap:.3g}")
    return f"{doc['name']}: {doc['status']} rho={rho}{more} contacts={doc['contacts']} ({doc['timings']['wall']:.2f} s)"


def row(d: dict) -> dict:
    doc = (d.get("config") or {}).get("document") or {}
    c, p = d.get("counters") or {}, d.get("problem") or {}
    return {"method": d.get("method"), "candidates": p.get("candidates"), "fingers": p.get("fingers"),
            "mu": (doc.get("grasp") or {}).get("mu"), "rho": d.get("rho"),
            "contacts": " ".join(map(str, d.get("contacts") or [])), "socp": c.get("socp"), "lp": c.get("lp"),
            "subproblem1": c.get("subproblem1"), "combinations": c.get("combinations")}


def plots(out: Path, rows: list[dict]) -> list[Path]:
    """Time, N_s2 and N_r against the candidates per finger count and method (REFS Fig. 13-16), rho
    against mu per finger count (Table I), where the runs vary them; one line per value of every
    other grid field that varies (:func:`rexfs.viz.plots.series_rows`)."""
    from ..viz.plots import plot_table_trend, series_rows

    written = []
    ok = [r for r in rows if r.get("status") in (OPTIMAL, INFEASIBLE) and r.get("candidates") is not None]
    if len({r["candidates"] for r in ok}) > 1:
        for key, label, fname in (("wall_s", "computation time T_c (s)", "time_vs_candidates.png"),
                                  ("socp", "Subproblem 2 solves N_s2 (count)", "n_s2_vs_candidates.png"),
                                  ("lp", "relaxed problems N_r (count)", "n_r_vs_candidates.png")):
            pts = [r for r in ok if isinstance(r.get(key), (int, float)) and r[key] > 0]
            if pts:
                pts = series_rows(pts, lambda r: f"{r['method']}, {r['fingers']} fingers", "candidates")
                written.append(plot_table_trend(out / fname, pts, x="candidates", y=key, series="series",
                                                legend_title="", xlabel="candidates N_c",
                                                ylabel=label, logy=True,
                                                title=f"{label} against candidates (REFS Fig. 13-16 style)"))
    opt = [r for r in ok if r.get("rho") is not None and r.get("mu") is not None]
    if len({r["mu"] for r in opt}) > 1:
        opt = series_rows(opt, lambda r: f"{r['fingers']} fingers", "mu")
        written.append(plot_table_trend(out / "rho_vs_mu.png", opt, x="mu", y="rho", series="series", logy=True,
                                        legend_title="", xlabel="friction coefficient mu",
                                        ylabel="rho (force unit)", title="rho against mu (REFS Table I style)"))
    return written


JOB = Job("search", parse, run, summary, row,
          ("method", "candidates", "fingers", "mu", "rho", "contacts", "socp", "lp", "subproblem1", "combinations"),
          plots=plots, options=options, sections=frozenset(SECTIONS - {"name", "job"}), schema=SearchConfig)

# SearchResult.save / plot / to_dict write and draw through this job (the search never imports it)
register_writer(RunWriter(save=save_result, record=unwritten_record, plot=plot_result))
