"""``job = "closure"``: force-closure synthesis (Dai-Majumdar-Tedrake section 3.1); the config format
is :mod:`rexfs.config.closure`, the files written those of :mod:`rexfs.closure.job`."""

from __future__ import annotations

from pathlib import Path

from ..config.closure import ClosureConfig, ClosureSpec, parse
from .base import Job


def run(spec: ClosureSpec, out_dir: Path, *, progress: bool = True, deadline: float | None = None,
        extra: dict | None = None):
    from ..closure.job import run_parsed

    return run_parsed(spec.shape, spec.options, spec.plot, spec.document, spec.source, out_dir, spec.name,
                      extra=extra, deadline=deadline)


def summary(res: dict) -> str:
    return f"{res['name']}: {res['status']} ({res['sdp_calls']} SDP calls, {res['time']:.2f} s)"


def row(d: dict) -> dict:
    check = d.get("check") or {}
    return {"shape": d.get("shape"), "contacts": d.get("n_contacts"), "mu": d.get("mu"), "cone": d.get("cone"),
            "sdp_calls": d.get("sdp_calls"), "inexact_sdp_calls": d.get("inexact_sdp_calls"),
            "attempts": len(d.get("attempts") or []), "check_passed": check.get("passed"),
            "q1": check.get("q1_linearized")}


def plots(out: Path, rows: list[dict]) -> list[Path]:
    """SDP calls and time against the number of contacts per shape and cone (Dai-Majumdar-Tedrake
    Fig. 10-11), one line per value of every other grid field that varies
    (:func:`rexfs.viz.plots.series_rows`)."""
    from ..viz.plots import plot_table_trend, series_rows

    pts = [r for r in rows if isinstance(r.get("contacts"), int) and isinstance(r.get("sdp_calls"), int)]
    if len({r["contacts"] for r in pts}) < 2:
        return []
    pts = series_rows(pts, lambda r: f"{r['shape']}, {r['cone']} cones", "contacts")
    return [plot_table_trend(out / fname, pts, x="contacts", y=key, series="series", legend_title="",
                             xlabel="contacts m", ylabel=label,
                             title=f"force closure: {label} against contacts (Fig. 10-11 style)")
            for key, label, fname in (("sdp_calls", "SDP calls (count)", "closure_sdp_calls.png"),
                                      ("wall_s", "time (s)", "closure_time.png"))]


JOB = Job("closure", parse, run, summary, row,
          ("shape", "contacts", "mu", "cone", "sdp_calls", "inexact_sdp_calls", "attempts", "check_passed", "q1"),
          plots=plots, sections=frozenset({"closure", "output"}), schema=ClosureConfig)
