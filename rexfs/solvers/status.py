"""The statuses a solver adapter returns: a part of the vocabulary of :mod:`rexfs.status`.

``OPTIMAL``: solved to the backend's full tolerances. ``INFEASIBLE``: the backend proved the
problem infeasible (a certificate exists). ``INEXACT``: converged to the backend's reduced
tolerances only (clarabel's ``AlmostSolved``); ``INEXACT_INFEASIBLE``: an infeasibility ray to
reduced accuracy only (``AlmostPrimalInfeasible``; :func:`rexfs.solvers.conic.infeasibility_proof`
may still turn it into a proof). Both are solver statuses, never a job's: a caller that cannot use
them reports ``NUMERICAL_FAILURE`` (:attr:`rexfs.solvers.conic.Solution.exact_status`).
``NUMERICAL_FAILURE``: anything else (iteration limit, stalled progress) after the adapter's
retries -- never counted as infeasible.
"""

from ..status import INEXACT, INEXACT_INFEASIBLE, INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL

__all__ = ["INEXACT", "INEXACT_INFEASIBLE", "INFEASIBLE", "NUMERICAL_FAILURE", "OPTIMAL"]
