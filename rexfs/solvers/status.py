"""The statuses a solver adapter returns: a part of the vocabulary of :mod:`rexfs.status`.

``OPTIMAL``: solved to the backend's full tolerances. ``INFEASIBLE``: the backend proved the
problem infeasible (a certificate exists). ``NUMERICAL_FAILURE``: anything else (iteration limit,
stalled progress, reduced accuracy) after the adapter's retries -- never counted as infeasible.
"""

from ..status import INFEASIBLE, NUMERICAL_FAILURE, OPTIMAL

__all__ = ["INFEASIBLE", "NUMERICAL_FAILURE", "OPTIMAL"]
