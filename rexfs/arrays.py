"""Array helpers shared by the immutable problem data."""

from __future__ import annotations

import numpy as np


def frozen(a, dtype=float) -> np.ndarray:
    """A read-only copy of ``a`` (problem data never changes after validation)."""
    a = np.array(a, dtype=dtype, copy=True)
    a.setflags(write=False)
    return a
