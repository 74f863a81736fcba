"""Solver statuses shared by every backend adapter.

``OPTIMAL``: solved to the backend's full tolerances. ``INFEASIBLE``: the backend proved the
problem infeasible (a certificate exists). ``INEXACT``: converged to the backend's reduced
tolerances only (clarabel's ``AlmostSolved``); ``INEXACT_INFEASIBLE``: an infeasibility ray to
reduced accuracy only (``AlmostPrimalInfeasible``; :func:`rexfs.solvers.conic.infeasibility_proof`
may still turn it into a proof). Both are solver statuses, never a job's: a caller that cannot use
them reports ``NUMERICAL_FAILURE`` (:attr:`rexfs.solvers.conic.Solution.exact_status`).
``NUMERICAL_FAILURE``: anything else (iteration limit, stalled progress) after the adapter's
retries -- never counted as infeasible.
"""

OPTIMAL = "optimal"
INFEASIBLE = "infeasible"
INEXACT = "inexact"
INEXACT_INFEASIBLE = "inexact_infeasible"
NUMERICAL_FAILURE = "numerical_failure"

# Run-level outcomes every job shares (besides the solver statuses above): a run stopped by its
# deadline (``--timeout``) or by SIGINT / SIGTERM still writes its best answer so far.
TIMEOUT = "timeout"
INTERRUPTED = "interrupted"
