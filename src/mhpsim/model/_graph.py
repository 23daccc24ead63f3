"""Compiled graph helper for robot shapes."""
import numpy as np
from numba import njit


@njit(cache=True)
def reached_from_first(neighbours):
    """(N,) bool: modules reachable from module 0 through joined faces (breadth-first)."""
    n = neighbours.shape[0]
    seen = np.zeros(n, np.bool_)
    queue = np.empty(n, np.int64)
    seen[0] = True
    queue[0] = 0
    head, tail = 0, 1
    while head < tail:
        i = queue[head]
        head += 1
        for f in range(neighbours.shape[1]):
            j = neighbours[i, f]
            if j >= 0 and not seen[j]:
                seen[j] = True
                queue[tail] = j
                tail += 1
    return seen
