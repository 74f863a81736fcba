"""The Dask worker plugin that carries one search's engine to every worker
(:mod:`rexfs.search.dask_search`). A module of its own because it needs Dask when imported, and
:mod:`rexfs.search.dask_search` imports without Dask; the driver imports it only to search on Dask."""

from __future__ import annotations

import copy

from distributed import WorkerPlugin


class EnginePlugin(WorkerPlugin):
    """The engine as the driver sent it (``engine``) and, on a worker, each thread's private copy:
    later units on that thread go on from their predecessors' solved combinations and duals. The
    scheduler hands the plugin to every worker, those that join or restart later included; when the
    driver unregisters it, the worker drops it and with it the copies."""

    def __init__(self, engine):
        self.engine, self.copies = engine, {}

    def copy_for(self, thread: int):
        """This thread's engine (a private copy, made on its first unit)."""
        local = self.copies.get(thread)
        if local is None:
            local = self.copies[thread] = copy.deepcopy(self.engine)
        return local
