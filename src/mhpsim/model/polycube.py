"""Random polycubes (polyominoes in 2D) grown by random face attachment (docs/shapes.md).

``random_polycube(n, seed)`` starts from one cell and repeats: pick a uniformly random
occupied cell and a uniformly random face direction; if the cell beyond that face is
empty, occupy it (with ``orthoconvex=True`` only if every axis-parallel line through it
then still meets the shape in one segment).  The draws are SplitMix64 numbers of the
seed alone (no NumPy generator, so a seed gives the same shape on every NumPy version).
"""
from __future__ import annotations

import functools

import numpy as np

from mhpsim.errors import MhpsimError
from mhpsim.model.robot import MAX_MODULES, Robot

_MASK = (1 << 64) - 1


def _splitmix(seed: int):
    state = (seed * 0x9E3779B97F4A7C15 + 0x632BE59BD9B4E019) & _MASK
    while True:
        state = (state + 0x9E3779B97F4A7C15) & _MASK
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
        yield z ^ (z >> 31)


def random_cells(n: int, seed: int, dim: int = 3, orthoconvex: bool = False) -> np.ndarray:
    """(n, dim) integer cells of a random face-connected shape (module docstring), read-only
    (the same seed's shape is grown once per process, up to ``_KEPT_MODULES`` modules)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_MODULES:
        raise MhpsimError(f"modules must be an integer in [1, {MAX_MODULES:,}], got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise MhpsimError(f"seed must be an integer in [0, 2^64), got {seed!r}")
    if dim not in (2, 3):
        raise MhpsimError(f"dim must be 2 or 3, got {dim!r}")
    n, seed = int(n), int(seed)
    if n <= _KEPT_MODULES:
        return _kept_cells(n, seed, dim, bool(orthoconvex))
    return _grow(n, seed, dim, bool(orthoconvex))


#: shapes of at most this many modules are remembered (read-only arrays, the last ``_KEPT`` asked)
_KEPT_MODULES = 10_000
_KEPT = 32


@functools.lru_cache(maxsize=_KEPT)
def _kept_cells(n: int, seed: int, dim: int, orthoconvex: bool) -> np.ndarray:
    return _grow(n, seed, dim, orthoconvex)


def _grow(n: int, seed: int, dim: int, orthoconvex: bool) -> np.ndarray:
    """The cells of :func:`random_cells` (checked arguments), read-only."""
    steps = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)][: 2 * dim]
    nd = len(steps)
    cells = [(0, 0, 0)]
    occ = {(0, 0, 0)}
    # per axis-parallel line (axis, the other two coordinates): [min, max] of its cells
    lines = [{(0, 0): [0, 0]} for _ in range(3)] if orthoconvex else None
    rnd = _splitmix(seed)
    tries, limit = 0, 2000 * n + 10_000
    while len(cells) < n:
        tries += 1
        if tries > limit:        # cannot happen for face attachment; a guard against an endless loop
            raise MhpsimError(f"could not grow {n} modules (seed {seed})")
        r = next(rnd)
        c = cells[(r & 0xFFFFFFFFFF) % len(cells)]         # low 40 bits: the cell
        d = steps[(r >> 40) % nd]                          # high 24 bits: the direction
        new = (c[0] + d[0], c[1] + d[1], c[2] + d[2])
        if new in occ:
            continue
        if orthoconvex:
            ok = True
            for a in range(dim):
                key = tuple(new[i] for i in range(3) if i != a)
                seg = lines[a].get(key)
                if seg is not None and not (new[a] == seg[0] - 1 or new[a] == seg[1] + 1):
                    ok = False
                    break
            if not ok:
                continue
            for a in range(dim):
                key = tuple(new[i] for i in range(3) if i != a)
                seg = lines[a].setdefault(key, [new[a], new[a]])
                seg[0], seg[1] = min(seg[0], new[a]), max(seg[1], new[a])
        occ.add(new)
        cells.append(new)
    arr = np.ascontiguousarray(np.array(cells, dtype=np.int64)[:, :dim])
    arr.setflags(write=False)
    return arr


def random_polycube(n: int, seed: int, dim: int = 3, orthoconvex: bool = False, module_size: float = 1.0) -> Robot:
    """The robot of :func:`random_cells`, named ``random-N-sS[-oc]``."""
    cells = random_cells(n, seed, dim, orthoconvex)
    name = f"random{'2d' if dim == 2 else ''}-{n}-s{seed}{'-oc' if orthoconvex else ''}"
    return Robot(cells, dim=dim, module_size=module_size, name=name)
