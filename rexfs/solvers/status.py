"""Solver statuses shared by every backend adapter.

``OPTIMAL``: solved to the backend's full tolerances. ``INFEASIBLE``: the backend proved the
problem infeasible (a certificate exists). ``NUMERICAL_FAILURE``: anything else (iteration limit,
stalled progress, reduced accuracy) after the adapter's retries -- never counted as infeasible.
"""

OPTIMAL = "optimal"
INFEASIBLE = "infeasible"
NUMERICAL_FAILURE = "numerical_failure"

# Run-level outcomes every job shares (besides the solver statuses above): a run stopped by its
# deadline (``--timeout``) or by SIGINT / SIGTERM still writes its best answer so far.
TIMEOUT = "timeout"
INTERRUPTED = "interrupted"
