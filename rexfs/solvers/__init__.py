"""One thin adapter per solver backend. Statuses are translated once, here, into
``"optimal"``, ``"infeasible"`` or ``"numerical_failure"`` (see :mod:`rexfs.solvers.status`)."""
