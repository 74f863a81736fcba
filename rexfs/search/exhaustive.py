"""Exhaustive search: Subproblem 1 at every combination, every vertex (the reference for tests).

Streams the combinations (memory independent of C(n, m)). The only shortcut is the one Subproblem 1
itself has: a combination stops at its first infeasible vertex.

Stopped early (deadline, interrupt), it returns its incumbent and the only lower bound it can prove
about the combinations it has not seen: 0 (``stopped``, ``lower_bound``).
"""

from __future__ import annotations

import time

import numpy as np

from ..problem.grasp_problem import GraspProblem
from ..solvers.status import NUMERICAL_FAILURE, OPTIMAL
from .subproblems import Subproblem2, subproblem1
from .combinations import combination_blocks
from .common import within
from .progress import Progress, SearchStopped
from .result import MethodOutcome


def search(problem: GraspProblem, *, tol: float, progress: Progress, criterion: str = "max") -> MethodOutcome:
    sp2 = Subproblem2(problem.data, problem.fingers, criterion)
    V = problem.wrench_set.vertices
    best, ties, unresolved = np.inf, [], []
    socp = done = 0
    total = problem.combinations
    t0 = time.perf_counter()
    stopped = None
    try:
        for blk in combination_blocks(problem.candidates.n, problem.fingers, 4096):
            for idx in blk:
                progress(lambda: f"{done}/{total} combinations, best {best * progress.value_scale:.6g}, {socp} SOCPs",
                         lambda: (total - done, None))
                r = subproblem1(sp2, idx, V)
                socp += r.solves
                done += 1
                if r.status == OPTIMAL:
                    if r.value < best:
                        best = r.value
                        ties = [(t, v) for t, v in ties if within(v, best, tol)]
                    if within(r.value, best, tol):
                        ties.append((tuple(idx.tolist()), r.value))
                elif r.status == NUMERICAL_FAILURE:
                    unresolved.append(tuple(idx))
    except SearchStopped as e:
        stopped = e
    out = MethodOutcome(best, [t for t, _ in ties], unresolved,
                        {"socp": socp, "lp": 0, "combinations": total, "subproblem1": done}, time.perf_counter() - t0)
    if stopped is not None and done < total:
        out.stopped, out.message = stopped.status, str(stopped)
    return out
