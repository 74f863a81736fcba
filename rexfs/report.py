"""``rexfs report DIR``: tables of every run below DIR, by job kind, and the plots that fit them.

Reads every ``result.json`` (and the ``error.json`` of failed runs) below DIR and writes
``report.csv`` (one row per run; the columns of the job kinds present, a column no run fills left
out), ``report.md`` (one table per job kind, with that kind's columns) and, where the runs vary
them, the paper-style figures:

* search runs: computation time, Subproblem 2 solves (N_s2) and relaxed problems (N_r) against the
  number of candidates per finger count and method (REFS Fig. 13-16), rho against mu per finger
  count (Table I);
* closure runs: SDP calls and time against the number of contacts per shape (Dai-Majumdar-Tedrake
  Fig. 10-11);
* reach runs: the merged reachability map of every target answered (Fig. 13-14);
* grasp runs: no plot (each run folder has its posture).

Each job kind is one entry of :data:`JOB_ROWS`: the function turning a ``result.json`` into its row,
and the columns it fills, in table order.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from .errors import InputError
from .io import write_text_atomic

COMMON = ["folder", "name", "job", "status"]
TAIL = ["wall_s", "message"]


def _search_row(d: dict) -> dict:
    doc = (d.get("config") or {}).get("document") or {}
    c, p = d.get("counters") or {}, d.get("problem") or {}
    return {"method": d.get("method"), "candidates": p.get("candidates"), "fingers": p.get("fingers"),
            "mu": (doc.get("grasp") or {}).get("mu"), "rho": d.get("rho"),
            "contacts": " ".join(map(str, d.get("contacts") or [])), "socp": c.get("socp"), "lp": c.get("lp"),
            "subproblem1": c.get("subproblem1"), "combinations": c.get("combinations")}


def _closure_row(d: dict) -> dict:
    check = d.get("check") or {}
    return {"shape": d.get("shape"), "contacts": d.get("n_contacts"), "mu": d.get("mu"), "cone": d.get("cone"),
            "sdp_calls": d.get("sdp_calls"), "inexact_sdp_calls": d.get("inexact_sdp_calls"),
            "attempts": len(d.get("attempts") or []), "check_passed": check.get("passed"),
            "q1": check.get("q1_linearized")}


def _reach_row(d: dict) -> dict:
    answers = d.get("answers") or []
    counts = d.get("counts") or {}
    nl = [a["nonlinear"] for a in answers if isinstance(a.get("nonlinear"), dict)]
    return {"targets": d.get("n_targets", len(answers)),
            **{k: counts.get(k) for k in ("reachable", "unreachable", "unknown", "numerical_failure")},
            "sdp_calls": sum(int(a.get("sdp_calls") or 0) for a in answers),
            "mean_time_s": d.get("mean_time"),
            "nonlinear_reached": sum(bool(n.get("reached")) for n in nl) if nl else None,
            "contradictions": (d.get("tolerance") or {}).get("contradictions")}


def _grasp_row(d: dict) -> dict:
    ch, s = d.get("chosen") or {}, d.get("search") or {}
    return {"rho": d.get("rho"), "rank": ch.get("rank"), "contacts": " ".join(map(str, ch.get("contacts") or [])),
            "rejected": len(d.get("rejected") or []), "search_status": s.get("status"), "search_rho": s.get("rho"),
            "search_s": s.get("time")}


# job kind -> (row of a result.json, its columns in table order)
JOB_ROWS = {
    "search": (_search_row, ["method", "candidates", "fingers", "mu", "rho", "contacts", "socp", "lp",
                             "subproblem1", "combinations"]),
    "closure": (_closure_row, ["shape", "contacts", "mu", "cone", "sdp_calls", "inexact_sdp_calls", "attempts",
                               "check_passed", "q1"]),
    "reach": (_reach_row, ["targets", "reachable", "unreachable", "unknown", "numerical_failure", "sdp_calls",
                           "mean_time_s", "nonlinear_reached", "contradictions"]),
    "grasp": (_grasp_row, ["rho", "rank", "contacts", "rejected", "search_status", "search_rho", "search_s"]),
}


def _folder(path: Path, root: Path) -> str:
    return str(path.parent.relative_to(root)) if path.parent != root else "."


NUMERIC = ("candidates", "fingers", "mu", "rho", "wall_s", "socp", "lp", "subproblem1", "combinations")


def _read(path: Path):
    """A JSON object from ``path``, or None when it is unreadable or not an object (a damaged run)."""
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):  # ValueError: bad JSON or bad UTF-8
        return None
    return d if isinstance(d, dict) else None


def _table(d: dict, key: str) -> dict:
    v = d.get(key)
    return v if isinstance(v, dict) else {}


def _clean(row: dict) -> dict:
    """Numbers where numbers belong and text elsewhere, so a tampered result.json cannot break the tables or plots."""
    for k in NUMERIC:
        v = row.get(k)
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) < 1e300
        row[k] = v if ok else None
    for k in ("name", "status", "method", "message"):
        if k in row and not isinstance(row[k], str):
            row[k] = None if row[k] is None else str(row[k])
    return row


def collect(root: Path) -> list[dict]:
    """One row per run below ``root``: ``job``, the common columns, the job kind's columns and the
    grid fields (``field:<dotted name>``); a failed run (``error.json`` only) has ``job = "failed"``,
    a damaged one (unreadable or malformed ``result.json``) ``status = "error"``. Each row keeps its
    ``result.json`` under the key ``_doc``."""
    rows = []
    for res in sorted(root.rglob("result.json")):
        d = _read(res)
        folder = _folder(res, root)
        job = (d.get("job") or "search") if d is not None else None
        if d is not None and isinstance(job, str) and job not in JOB_ROWS:
            continue
        try:
            timings = _table(d, "timings")
            row = {"folder": folder, "name": d.get("name"), "job": job, "status": d.get("status"),
                   **JOB_ROWS[job][0](d), "wall_s": timings.get("wall", timings.get("total")),
                   "message": d.get("message", ""), **{f"field:{k}": v for k, v in _table(d, "fields").items()},
                   "_doc": d}
        except (AttributeError, TypeError, ValueError, KeyError):  # None (unreadable) or fields of the wrong shape
            row = {"folder": folder, "job": job or "search", "status": "error", "message": "unreadable result.json"}
        rows.append(_clean(row))
    for err in sorted(root.rglob("error.json")):
        if (err.parent / "result.json").exists():
            continue
        e = _read(err)
        if e is not None:
            rows.append(_clean({"folder": _folder(err, root), "job": "failed", "status": e.get("status", "error"),
                                "message": e.get("message", "")}))
    return rows


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _columns(rows: list[dict], kinds) -> list[str]:
    """The common columns, those of ``kinds`` and the grid fields, less any that no row fills."""
    cols = list(COMMON)
    for kind in kinds:
        cols += [c for c in JOB_ROWS.get(kind, (None, []))[1] if c not in cols]
    cols += TAIL + sorted({k for r in rows for k in r if k.startswith("field:")})
    return [c for c in cols if any(_fmt(r.get(c)) != "" for r in rows)]


def _markdown_table(rows: list[dict], cols: list[str]) -> list[str]:
    return (["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
            + ["| " + " | ".join(_fmt(r.get(k)).replace("|", "\\|") for k in cols) + " |" for r in rows])


def write_report(root: Path, out: Path | None = None) -> list[Path]:
    """Write ``report.csv``, ``report.md`` and the plots into ``out`` (default ``root``); returns
    the paths written."""
    if not Path(root).is_dir():
        raise InputError("no such folder" if not Path(root).exists() else "not a folder", source=str(root))
    out = out or root
    rows = collect(root)
    kinds = [k for k in (*JOB_ROWS, "failed") if any(r["job"] == k for r in rows)]
    cols = _columns(rows, kinds)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    w.writerows([{k: _fmt(r.get(k)) for k in cols} for r in rows])
    written = [write_text_atomic(out / "report.csv", buf.getvalue())]
    summary = ", ".join(f"{sum(r['job'] == k for r in rows)} {k}" for k in kinds)
    md = [f"# Report of {root}", "", f"{len(rows)} runs" + (f": {summary}." if rows else "."), ""]
    for kind in kinds:
        sel = [r for r in rows if r["job"] == kind]
        md += [f"## {kind} ({len(sel)})", ""] + _markdown_table(sel, _columns(sel, [kind])) + [""]
    written.append(write_text_atomic(out / "report.md", "\n".join(md)))
    written += _search_plots(out, [r for r in rows if r["job"] == "search"])
    written += _closure_plots(out, [r for r in rows if r["job"] == "closure"])
    written += _reach_plots(out, [r for r in rows if r["job"] == "reach"])
    return written


def _search_plots(out: Path, rows: list[dict]) -> list[Path]:
    from .plotting import plot_table_trend

    written = []
    ok = [r | {"series": f"{r['method']}, {r['fingers']} fingers"} for r in rows
          if r.get("status") in ("optimal", "infeasible") and r.get("candidates") is not None]
    if len({r["candidates"] for r in ok}) > 1:
        for key, label, fname in (("wall_s", "computation time T_c (s)", "time_vs_candidates.png"),
                                  ("socp", "Subproblem 2 solves N_s2", "n_s2_vs_candidates.png"),
                                  ("lp", "relaxed problems N_r", "n_r_vs_candidates.png")):
            pts = [r for r in ok if isinstance(r.get(key), (int, float)) and r[key] > 0]
            if pts:
                written.append(plot_table_trend(out / fname, pts, x="candidates", y=key, series="series",
                                                xlabel="candidates N_c", ylabel=label, logy=True,
                                                title=f"{label} against candidates (REFS Fig. 13-16 style)"))
    opt = [r | {"series": f"{r['fingers']} fingers"} for r in ok if r.get("rho") is not None and r.get("mu") is not None]
    if len({r["mu"] for r in opt}) > 1:
        written.append(plot_table_trend(out / "rho_vs_mu.png", opt, x="mu", y="rho", series="series", logy=True,
                                        xlabel="friction coefficient mu", ylabel="rho",
                                        title="rho against mu (REFS Table I style)"))
    return written


def _closure_plots(out: Path, rows: list[dict]) -> list[Path]:
    from .plotting import plot_table_trend

    pts = [r | {"series": f"{r['shape']}, {r['cone']} cones"} for r in rows
           if isinstance(r.get("contacts"), int) and isinstance(r.get("sdp_calls"), int)]
    if len({r["contacts"] for r in pts}) < 2:
        return []
    return [plot_table_trend(out / fname, pts, x="contacts", y=key, series="series", xlabel="contacts", ylabel=label,
                             title=f"force closure: {label} against contacts (Fig. 10-11 style)")
            for key, label, fname in (("sdp_calls", "SDP calls", "closure_sdp_calls.png"),
                                      ("wall_s", "time (s)", "closure_time.png"))]


def _reach_plots(out: Path, rows: list[dict]) -> list[Path]:
    answers = [a for r in rows for a in r["_doc"].get("answers") or []
               if isinstance(a, dict) and {"target", "outcome", "sdp_calls"} <= set(a)]
    if len(rows) < 2 or not answers:
        return []  # one run's map is its own reach.png
    from .robots.plot import plot_reach_map

    return [plot_reach_map(out / "reach_map.png", [a["target"] for a in answers], [a["outcome"] for a in answers],
                           [a["sdp_calls"] for a in answers], title=f"{len(answers)} targets of {len(rows)} runs")]
