"""``rexfs report DIR``: tables of every run below DIR, by job kind, and the plots that fit them.

Reads every ``result.json`` (:class:`rexfs.problem.run_folder.RunFolder`) and the ``error.json`` of failed
runs below DIR, each through the strict reader (:func:`rexfs.io.read_json`: a file it refuses stops the
report, naming it), and writes
``report.csv`` (one row per run; the columns of the job kinds present, a column no run fills left
out), ``report.md`` (one table per job kind, with that kind's columns) and, where the runs vary
them, the paper-style figures:

* search runs (:func:`rexfs.jobs.search.plots`): computation time, Subproblem 2 solves (N_s2) and
  relaxed problems (N_r) against the number of candidates per finger count and method (REFS
  Fig. 13-16), rho against mu per finger count (Table I);
* closure runs (:func:`rexfs.jobs.closure.plots`): SDP calls and time against the number of contacts
  per shape (Dai-Majumdar-Tedrake Fig. 10-11);
* reach runs (:func:`rexfs.jobs.reach.plots`): the merged reachability map of every target answered
  (Fig. 13-14);
* grasp runs: no plot (each run folder has its posture).

Each job kind brings its own row, columns and plots through the registry (:data:`rexfs.jobs.JOBS`:
``row``, ``columns``, ``plots``); this module knows no kind by name.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..errors import InputError
from ..io import read_json, write_text_atomic
from ..jobs import DEFAULT, JOBS
from ..problem.run_folder import RESULT, RunFolder
from ..status import ERROR

COMMON = ["folder", "name", "job", "status"]
TAIL = ["wall_s", "message"]


def _folder(path: Path, root: Path) -> str:
    return str(path.parent.relative_to(root)) if path.parent != root else "."


NUMERIC = ("candidates", "fingers", "mu", "rho", "wall_s", "socp", "lp", "subproblem1", "combinations")


def _read(path: Path):
    """The JSON object of ``path``, None when it is another JSON value (a damaged run, reported as such);
    a file the strict reader refuses (:func:`rexfs.io.read_json`: not JSON, a key twice, NaN, nested too
    deep) is an InputError naming it: no table shows a value read from an ambiguous file."""
    d = read_json(path)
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
    for res in sorted(root.rglob(RESULT)):
        d = RunFolder(res.parent).document  # strict (a file it refuses stops the report, naming it)
        d = d if isinstance(d, dict) else None  # another JSON value: a damaged run, reported as such
        folder = _folder(res, root)
        job = (d.get("job") or DEFAULT) if d is not None else None
        if d is not None and isinstance(job, str) and job not in JOBS:
            continue
        try:
            timings = _table(d, "timings")
            row = {"folder": folder, "name": d.get("name"), "job": job, "status": d.get("status"),
                   **JOBS[job].row(d), "wall_s": timings.get("wall", timings.get("total")),
                   "message": d.get("message", ""), **{f"field:{k}": v for k, v in _table(d, "fields").items()},
                   "_doc": d}
        except (AttributeError, TypeError, ValueError, KeyError):  # None (unreadable) or fields of the wrong shape
            row = {"folder": folder, "job": job or DEFAULT, "status": ERROR, "message": "unreadable result.json"}
        rows.append(_clean(row))
    for err in sorted(root.rglob("error.json")):
        if (err.parent / RESULT).exists():
            continue
        e = _read(err)
        if e is not None:
            rows.append(_clean({"folder": _folder(err, root), "job": "failed", "status": e.get("status", ERROR),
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
        cols += [c for c in (JOBS[kind].columns if kind in JOBS else ()) if c not in cols]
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
    kinds = [k for k in (*JOBS, "failed") if any(r["job"] == k for r in rows)]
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
    for name, job in JOBS.items():
        if job.plots is not None:
            written += job.plots(out, [r for r in rows if r["job"] == name])
    return written
