"""Batch-independent sums.

NumPy's reductions choose their loop order from the array's shape: summing a row along
its contiguous axis uses pairwise blocks whose grouping can differ between a (1, F)
and a (100, F) array, so a trial's result could change in the last bit with the batch
size.  :func:`firstsum` avoids that: it sums over the *first* axis of a C-contiguous
array whose remaining axes are flattened to at least two columns, which NumPy
evaluates as ``out += a[i]`` for i = 0, 1, ..., n-1 -- every output element's terms
are added in the same sequential order whatever the other axes' sizes.  The tests
check batch sizes 1, 5, 7, 12 and 100 give bit-identical trials.
"""
from __future__ import annotations

import numpy as np


def firstsum(a: np.ndarray) -> np.ndarray:
    """Sum over axis 0, adding the terms sequentially in index order."""
    a = np.ascontiguousarray(a)
    n, rest = a.shape[0], a.shape[1:]
    if n == 0:
        return np.zeros(rest, dtype=a.dtype)
    flat = a.reshape(n, -1)
    if flat.shape[1] < 2:                       # keep NumPy on its row-by-row loop
        flat = np.concatenate([flat, np.zeros((n, 2 - flat.shape[1]), dtype=a.dtype)], axis=1)
        return flat.sum(axis=0)[: int(np.prod(rest, dtype=int))].reshape(rest)
    return flat.sum(axis=0).reshape(rest)


def lastsum(a: np.ndarray) -> np.ndarray:
    """Sum over the last axis (sequentially, via :func:`firstsum`)."""
    return firstsum(np.moveaxis(a, -1, 0))
