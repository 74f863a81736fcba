"""The point contact's support value (:meth:`.point.PointContact.support`) as one compiled loop: the
search evaluates it for every candidate at every new dual, a few at a time, where numpy's dozen
passes over (n, K) temporaries cost more than the arithmetic. Imported on first use (numba's start-up
is not charged to ``import rexfs``)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, boundscheck=False)
def coulomb_support(g, n_in, mu):
    """sigma (n, K): ``|g|`` if ``g_t <= mu g_n``, else ``max(0, (g_n + mu g_t) / sqrt(1 + mu^2))``, with
    ``g_n = g . n_in``, ``g_t = sqrt(|g|^2 - g_n^2)`` -- the formula of the numpy version, term by term."""
    n, K, d = g.shape
    out = np.empty((n, K))
    for i in range(n):
        m = mu[i]
        scale = np.sqrt(1.0 + m * m)
        for k in range(K):
            gn, gsq = 0.0, 0.0
            for j in range(d):
                gn += g[i, k, j] * n_in[i, j]
                gsq += g[i, k, j] * g[i, k, j]
            gt = np.sqrt(max(gsq - gn * gn, 0.0))
            out[i, k] = np.sqrt(gsq) if gt <= m * gn else max(0.0, (gn + m * gt) / scale)
    return out
