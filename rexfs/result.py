"""The result protocol: what the run of every job kind returns (scipy's ``OptimizeResult`` in spirit).

A result has ``status`` (a word of :mod:`rexfs.status`), ``message``, ``counters`` (what the run
counted: solver calls, targets, ...), ``timings`` (seconds; ``wall``: the whole run) and
``to_dict()``, which *is* ``result.json``: a run writes it with :func:`write_result`, last (a result
never points at missing files), and adds nothing after.
"""

from __future__ import annotations

import functools
import platform
import subprocess
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Callable, ClassVar, Protocol, runtime_checkable

from ._version import __version__
from .io import write_json_atomic

RESULT = "result.json"

# rexfs is unit-agnostic (eq. 5 is homogeneous, see rexfs.problem.scaling): every number is in the
# units of the config; the bundled configs and the README use SI, which result.json states
UNITS = {"convention": "the config's units; SI by convention", "length": "m", "force": "N", "moment": "N m",
         "time": "s", "angle": "rad (joint angles; a config's rpy are in degrees)"}


@runtime_checkable
class Result(Protocol):
    """What every job's run returns."""

    @property
    def status(self) -> str: ...

    @property
    def message(self) -> str: ...

    @property
    def counters(self) -> dict: ...

    @property
    def timings(self) -> dict: ...

    def to_dict(self) -> dict: ...


@functools.cache
def environment() -> dict:
    """The versions a result was computed with: rexfs, python and the numerical libraries, and the
    git commit of the rexfs source when it runs from a git checkout (else None)."""
    def dist(name):
        try:
            return version(name)
        except PackageNotFoundError:
            return None

    root = Path(__file__).resolve().parent.parent
    commit = None
    if (root / "pyproject.toml").exists():  # a source checkout, not an install inside someone's repository
        try:
            commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                                    timeout=5).stdout.strip() or None
        except (OSError, subprocess.SubprocessError):  # no git
            commit = None
    return {"rexfs": __version__, "python": platform.python_version(),
            **{name: dist(name) for name in ("numpy", "scipy", "clarabel")}, "git_commit": commit}


def header(name: str, job: str, run: dict | None) -> dict:
    """The keys ``result.json`` opens with: the version, ``name``, ``job`` and the runner's keys
    (``run``: ``run_id`` and the sweep ``fields``; None outside a batch)."""
    return {"rexfs_version": __version__, "name": name, "job": job, **(run or {})}


@dataclass(kw_only=True)
class JobRecord:
    """What the result of every job kind holds besides its own fields, and how its ``result.json``
    ends. A kind's result subclasses it (as a ``@dataclass``), sets ``job``, defines ``name``,
    ``status``, ``message``, ``counters``, ``timings`` and ``to_dict()`` as ``self.document(body)``.

    ``run``: the runner's keys ``result.json`` opens with (None outside a batch); ``files``: the
    files written (``{"plot": "reach.png"}``); ``plot_error``: why a plot failed (the result stands)."""

    job: ClassVar[str] = ""
    run: dict | None = None
    files: dict = field(default_factory=dict)
    plot_error: str | None = None

    def __repr__(self) -> str:  # a line, not the arrays (a kind's @dataclass(repr=False) keeps it)
        facts = "".join(f", {k}={v}" for k, v in self.facts().items())
        return f"{type(self).__name__}(name={self.name!r}, status={self.status!r}{facts}, {self.timings['wall']:.3g} s)"

    def facts(self) -> dict:
        """What the one-line ``repr`` shows besides the name, status and wall time (formatted values)."""
        return {}

    def document(self, body: dict) -> dict:
        """``result.json``: :func:`header`, the kind's ``body``, then ``counters``, ``timings``,
        :data:`UNITS`, the :func:`environment` and the files (:func:`with_files`)."""
        out = {**header(self.name, self.job, self.run), **body, "counters": self.counters, "timings": self.timings,
               "units": UNITS, "environment": environment()}
        return with_files(out, self.files, self.plot_error)


def write_result(result: Result, out_dir: Path) -> Result:
    """Write ``result.to_dict()`` as ``out_dir/result.json``; returns ``result``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out_dir / RESULT, result.to_dict())
    return result


def with_files(doc: dict, files: dict, plot_error: str | None) -> dict:
    """``doc`` with the ``files`` written (when any) and the ``plot_error`` (when a plot failed)."""
    return doc | ({"files": files} if files else {}) | ({} if plot_error is None else {"plot_error": plot_error})


def draw(path: Path, plot: Callable[[Path], object]) -> tuple[dict, str | None]:
    """``plot(path)``, guarded: a plot never loses a result. Returns the ``files`` entry
    (``{"plot": path.name}``) and None, or no file and why the plot failed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        plot(path)
    except Exception as exc:  # report, do not fail the run
        return {}, str(exc)
    return {"plot": path.name}, None
