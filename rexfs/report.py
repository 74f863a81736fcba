"""``rexfs report DIR``: one table of every run below DIR and the REFS paper's plots.

Reads every ``result.json`` (and ``error.json`` of failed runs) below DIR and writes
``report.csv``, ``report.md`` and, where the runs vary them, the paper-style figures:
computation time, Subproblem 2 solves (N_s2) and relaxed problems (N_r) against the number of
candidates per finger count and method (REFS Fig. 13-16), and rho against mu per finger count
(Table I).
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from .errors import InputError
from .io import write_text_atomic

COLUMNS = ["folder", "name", "status", "method", "candidates", "fingers", "mu", "rho", "contacts", "wall_s",
           "socp", "lp", "subproblem1", "combinations", "message"]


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
    rows = []
    for res in sorted(root.rglob("result.json")):
        d = _read(res)
        folder = str(res.parent.relative_to(root)) if res.parent != root else "."
        if d is None:
            rows.append({"folder": folder, "status": "error", "message": "unreadable result.json"})
            continue
        if d.get("job") not in (None, "search"):
            continue
        doc = _table(_table(d, "config"), "document")
        c, problem, timings = _table(d, "counters"), _table(d, "problem"), _table(d, "timings")
        contacts = d.get("contacts") if isinstance(d.get("contacts"), list) else []
        rows.append(_clean({
            "folder": folder,
            "name": d.get("name"), "status": d.get("status"), "method": d.get("method"),
            "candidates": problem.get("candidates"), "fingers": problem.get("fingers"),
            "mu": _table(doc, "grasp").get("mu"), "rho": d.get("rho"),
            "contacts": " ".join(map(str, contacts)),
            "wall_s": timings.get("wall", timings.get("total")),
            "socp": c.get("socp"), "lp": c.get("lp"), "subproblem1": c.get("subproblem1"),
            "combinations": c.get("combinations"), "message": d.get("message", ""),
            **{f"field:{k}": v for k, v in _table(d, "fields").items()},
        }))
    for err in sorted(root.rglob("error.json")):
        if (err.parent / "result.json").exists():
            continue
        e = _read(err)
        if e is None:
            continue
        rows.append(_clean({"folder": str(err.parent.relative_to(root)), "status": e.get("status", "error"),
                            "message": e.get("message", "")}))
    return rows


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def write_report(root: Path, out: Path | None = None) -> list[Path]:
    from .plotting import plot_table_trend

    if not Path(root).is_dir():
        raise InputError("no such folder" if not Path(root).exists() else "not a folder", source=str(root))
    out = out or root
    rows = collect(root)
    cols = COLUMNS + sorted({k for r in rows for k in r if k.startswith("field:")})
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    w.writerows([{k: _fmt(r.get(k)) for k in cols} for r in rows])
    written = [write_text_atomic(out / "report.csv", buf.getvalue())]
    md = [f"# Report of {root}", "", f"{len(rows)} runs.", "", "| " + " | ".join(cols) + " |",
          "|" + "---|" * len(cols)]
    md += ["| " + " | ".join(_fmt(r.get(k)) for k in cols) + " |" for r in rows]
    written.append(write_text_atomic(out / "report.md", "\n".join(md) + "\n"))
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
