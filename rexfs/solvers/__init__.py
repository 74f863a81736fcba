"""The solver seam: the only package that imports a solver backend.

* :mod:`.conic`: a conic program described once (neutral cones, :class:`~.conic.ConicProblem`) and
  what comes back (:class:`~.conic.Solution`);
* :mod:`.clarabel_conic`: the clarabel adapter (one-shot solves and the in-place re-solved template);
* :mod:`.highs_lp`: the HiGHS adapter for linear programs (through ``scipy.optimize.linprog``);
* :mod:`.status`: the statuses every adapter translates its backend's into, once.
"""
