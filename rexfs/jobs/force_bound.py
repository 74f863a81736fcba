"""A position tolerance's force bound R, derived by searches: the one value of a search config that
needs a search, so the search job derives it (the config parser, :mod:`rexfs.config.search`, only
declares the values; :func:`rexfs.config.search.needs_force_bound` says when R is still to be found).

R is the fixed point of :func:`rexfs.problem.margins.force_bound`: each step searches the robust problem
under the current R with the config's own method, tol and jobs, and keeps its certified optimum.
"""

from __future__ import annotations

from dataclasses import replace

from ..config.search import RunConfig, needs_force_bound
from ..config.search import load_config as load_declared
from ..errors import InputError


def derive_force_bound(cfg: RunConfig) -> RunConfig:
    """``cfg`` with its position tolerance's force bound R and the robust problem under it, where the config
    records no R (else ``cfg`` itself): R by searches of the config's own method, tol and jobs (not a
    ``--method`` override), each a certified optimum. InputError naming ``grasp.position_tolerance`` (and
    the config file) when no R is found."""
    from ..problem.margins import force_bound, robust
    from ..search import solve

    if not needs_force_bound(cfg.margins):
        return cfg

    def rho_of(problem):
        r = solve(problem, cfg.method, tol=cfg.tol, jobs=cfg.jobs)
        return r.rho if r.status == "optimal" else None

    try:
        margins = replace(cfg.margins, force_bound=force_bound(cfg.nominal, cfg.margins, rho_of))
        return replace(cfg, margins=margins, problem=robust(cfg.nominal, margins))
    except InputError as e:
        raise e.located(None if cfg.path is None else str(cfg.path)) from None


def load_config(path) -> RunConfig:
    """The search config at ``path`` ready to run: :func:`rexfs.config.search.load_config` (the declared
    values, checked) and the position tolerance's force bound derived (:func:`derive_force_bound`)."""
    return derive_force_bound(load_declared(path))
