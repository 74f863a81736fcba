"""Streaming enumeration of contact combinations, in lexicographic order, in numpy blocks."""

from __future__ import annotations

import itertools
from math import comb

import numpy as np


def combination_blocks(n: int, m: int, block: int = 65536):
    """Yield (b, m) int arrays of all m-subsets of range(n), ascending inside each row,
    lexicographic across rows; memory is O(block), never O(C(n, m))."""
    it = itertools.combinations(range(n), m)
    while True:
        chunk = np.fromiter(itertools.chain.from_iterable(itertools.islice(it, block)), dtype=np.int32)
        if chunk.size == 0:
            return
        yield chunk.reshape(-1, m)


def all_combinations(n: int, m: int) -> np.ndarray:
    """All C(n, m) combinations as one (C, m) array (the paper's LIST)."""
    out = np.empty((comb(n, m), m), dtype=np.int32)
    pos = 0
    for blk in combination_blocks(n, m):
        out[pos: pos + len(blk)] = blk
        pos += len(blk)
    return out
