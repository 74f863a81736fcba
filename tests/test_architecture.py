"""The package's shape: no import circle anywhere in ``rexfs/``, and the solver backends (clarabel, scipy's
HiGHS entry points ``linprog`` / ``milp``, ``highspy``, qpsolvers and osqp) only behind ``rexfs/solvers/``.

Imports are read from the source (``ast``), every one of them: module-level and function-local,
relative (``from .x import y``) and absolute (``import rexfs.x``). ``from . import name`` counts as
an import of the submodule ``name`` when there is one, else of the package itself (its
``__init__.py``). A package's ``__init__`` that a submodule import runs implicitly is not an edge:
only what a module names.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "rexfs"

HIGHS_ENTRY_POINTS = {"linprog", "milp"}  # scipy.optimize's HiGHS front ends


def _modules() -> dict[str, Path]:
    mods = {}
    for f in sorted(PKG.rglob("*.py")):
        parts = list(f.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = f
    return mods


def _imports(name: str, path: Path, modules) -> set[str]:
    """The rexfs modules that ``name`` (at ``path``) imports anywhere in its source."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                base = ".".join(base + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            # `from base import x`: the submodule base.x when it exists, else base itself
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in modules and "." in t:  # `import rexfs.a.b.attr`-style names
                t = t.rpartition(".")[0]
            if t in modules and t != name:
                found.add(t)
    return found


def _third_party(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names.add(node.module.split(".")[0])
    return names


def _highs_uses(path: Path) -> set[str]:
    """scipy's HiGHS entry points (and ``highspy``) that a module imports or calls as attributes."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    uses = {"highspy"} & _third_party(path)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("scipy"):
            uses |= {a.name for a in node.names} & HIGHS_ENTRY_POINTS
        elif isinstance(node, ast.Attribute) and node.attr in HIGHS_ENTRY_POINTS:
            uses.add(node.attr)
    return uses


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected component of more than one module (Tarjan), each as one cycle through it."""
    index, low, stack, on, comps = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(comp)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_one_cycle(graph, set(c)) for c in comps]


def _one_cycle(graph, comp: set[str]) -> list[str]:
    """A shortest cycle inside a strongly connected component (breadth-first from its first module)."""
    start = min(comp)
    prev, queue = {start: None}, [start]
    for v in queue:
        for w in sorted(graph[v] & comp):
            if w == start:
                path = [v]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])
                return [start, *reversed(path[:-1]), start] if len(path) > 1 else [start, v, start]
            if w not in prev:
                prev[w] = v
                queue.append(w)
    return sorted(comp)


def import_graph() -> dict[str, set[str]]:
    modules = _modules()
    return {m: _imports(m, p, modules) for m, p in modules.items()}


def test_the_graph_sees_every_kind_of_import():
    g = import_graph()
    assert "rexfs.jobs" in g["rexfs.cli"]  # function-local, relative
    assert "rexfs.jobs.search" in g["rexfs.jobs"]  # from . import search
    assert "rexfs.stopping" in g["rexfs.jobs.base"]  # from ..stopping import ..., in a function
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c", "a"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_stopping_is_the_ground_floor():
    """Deadlines and interrupts (rexfs.stopping) import nothing from rexfs but the status words, and the
    jobs outside the search take them from there, not from the search's progress module."""
    g = import_graph()
    assert g["rexfs.stopping"] <= {"rexfs.status", "rexfs.exit_codes", "rexfs.errors"}
    users = ["rexfs.jobs.base", "rexfs.bmi.sequential_sdp", "rexfs.closure.job", "rexfs.robots.reach_job",
             "rexfs.experiments.runner"]
    assert all("rexfs.stopping" in g[m] and "rexfs.search.progress" not in g[m] for m in users)


def test_no_import_cycle():
    cycles = _cycles(import_graph())
    assert not cycles, "import cycles in rexfs/:\n" + "\n".join("  " + " -> ".join(c) for c in cycles)


def _outside_the_seam():
    return {m: p for m, p in _modules().items() if m != "rexfs.solvers" and not m.startswith("rexfs.solvers.")}


def test_clarabel_only_behind_the_solver_seam():
    users = sorted(m for m, p in _outside_the_seam().items() if "clarabel" in _third_party(p))
    assert not users, f"clarabel imported outside rexfs/solvers/: {users}"


def test_highs_only_behind_the_solver_seam():
    users = {m: sorted(u) for m, p in _outside_the_seam().items() if (u := _highs_uses(p))}
    assert not users, f"scipy's HiGHS (linprog / milp / highspy) used outside rexfs/solvers/: {users}"
    assert _highs_uses(PKG / "solvers" / "highs_lp.py") == {"linprog"}  # the check sees the adapter's own call


def test_qp_solvers_only_behind_the_solver_seam():
    users = sorted(m for m, p in _outside_the_seam().items() if {"qpsolvers", "osqp"} & _third_party(p))
    assert not users, f"qpsolvers / osqp imported outside rexfs/solvers/: {users}"
    assert {"qpsolvers", "osqp"} <= _third_party(PKG / "solvers" / "qp.py")  # the check sees the adapter's imports
