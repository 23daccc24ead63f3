"""Direction tables that spare most sight-line traversals of non-box robots.

For every occludable face (:func:`mhpsim.engine.plan.sense_tables`), the directions in
front of it are split into B x B bins (B = 64, or 32 where 64 would not fit: ``BIN_CHOICES``) and a bin is marked when some ray
from the face's sensor (its centre) in a direction of the bin might meet an occupied
cell.  A goal whose direction falls in an unmarked bin is in plain sight, whatever its
distance: the engine skips the traversal (:func:`mhpsim.engine.kernels.sight_table`).
The marking is conservative, so the readings are exactly those of the traversal:

* a direction in front of the face (depth z > 0 along its normal, lateral offsets x, y
  in lattice units) is written as the ratios (x / z, y / z) and compressed to
  s = t / (1 + |t|) in (-1, 1), cut into B equal bins per axis;
* the ratios of the points of a cell (its cube widened by 1e-9 on every side, depth
  clipped to z >= 0) lie in a rectangle: [min x / z, max x / z] x [min y / z, max y / z]
  over the cube; every bin the rectangle touches (widened by 1e-9 in s) is marked;
* a cell of the layer beside the face's plane (its depths reach 0) has unbounded ratios, and its
  rectangle spans whole rows and columns of the table, far wider than the directions it covers:
  there a bin of the rectangle is marked only where some point of the widened cube has its direction
  in the bin widened by 1e-9 (:func:`_meets`: the ratio bounds are linear conditions on the depth,
  met by an interval of depths; exact, so still conservative). On ``random-1000-s10`` this leaves 56%
  of the bins marked instead of 61% and spares about 30 of the 50 traversals a step that found a
  grazing sight line clear (docs/performance.md);
* only cells with a part in front of the face's plane are considered (the traversal
  only steps forward along the normal);
* a bin is also given a depth beyond which it is surely blocked: the deepest point at which
  one of its four corner rays enters a cell that all four meet (the cube shrunk by 1e-9;
  the directions that meet a cube form a convex set, so every ray of the bin meets it);
  a goal deeper than that (plus 1e-9) is blocked, whatever cell the traversal would find
  first.  Bins at the table's border (unbounded ratios) never are;
* the bins with such a depth are also marked *sure* in a second bit table, and each face has a
  *far* depth, the largest of its finite depths (plus the same 1e-9): a goal deeper than that is
  blocked in every sure bin, so the engine reads one bit where it would read the bin's depth.
  The depths (B^2 floats a face, too large to stay in the cache for a robot of a thousand
  faces) are then read only for goals within the face's far depth, which with the goal many
  body lengths away is rare.  The readings are the same either way.

The table costs one pass over the cells per occludable face and 17.4 KB (B = 64) or
4.4 KB (B = 32); above
``MAX_PAIRS`` face-cell pairs or ``MAX_TABLE_BYTES`` (a robot of many thousand modules) the
robot has no tables and every face is traced, as without them (same readings, no saving).
"""
from __future__ import annotations

import numpy as np
from mhpsim.engine.jit import njit

#: bins per axis of each face's table, finest first: a robot gets the finest whose tables fit in
#: ``MAX_TABLE_BYTES`` (64 bins: 17.4 KB a face, so up to about 3,850 occludable faces; 32 bins:
#: 4.4 KB, about 15,250 faces).  Finer bins leave fewer directions undecided (traced).
BIN_CHOICES = (64, 32)


def words(bins: int) -> int:
    """uint64 words of one face's marks."""
    return (bins * bins + 63) // 64


def table_bytes(faces: int, bins: int) -> int:
    """Bytes of the tables of ``faces`` faces at ``bins`` bins per axis (marks, sure marks, float32
    depths and the far depth)."""
    return faces * (16 * words(bins) + 4 * bins * bins + 8)


#: most face-cell pairs examined (about a second on one core) ...
MAX_PAIRS = 200_000_000
#: ... and most bytes of tables; above either the robot has no tables (shape (O, 0)) and
#: every sight line is traced
MAX_TABLE_BYTES = 64 * 2**20
_EPS = 1e-9


@njit(cache=True, inline="always")
def _squash(t):
    if t == np.inf:
        return 1.0
    if t == -np.inf:
        return -1.0
    return t / (1.0 + abs(t))


@njit(cache=True, inline="always")
def _bin(s, nb):
    b = int((s + 1.0) * 0.5 * nb) if s > -1.0 else 0
    return min(max(b, 0), nb - 1)


@njit(cache=True, inline="always")
def _ratio_range(x0, x1, z0, z1):
    """[min, max] of x / z over x in [x0, x1], z in [z0, z1] (0 <= z0 < z1; z0 = 0: unbounded)."""
    lo = x0 / z1 if x0 >= 0.0 else (x0 / z0 if z0 > 0.0 else -np.inf)
    hi = (x1 / z0 if z0 > 0.0 else np.inf) if x1 >= 0.0 else x1 / z1
    return lo, hi


@njit(cache=True, inline="always")
def _entry_depth(tx, ty, x0, x1, y0, y1, z0, z1):
    """Depth at which the ray (tx z, ty z, z), z > 0, enters the box, or +inf if it misses it."""
    lo, hi = z0, z1
    for t, a0, a1 in ((tx, x0, x1), (ty, y0, y1)):
        if t == 0.0:
            if not (a0 < 0.0 < a1):
                return np.inf
        else:
            e, f = a0 / t, a1 / t
            if e > f:
                e, f = f, e
            lo, hi = max(lo, e), min(hi, f)
    return lo if lo < hi else np.inf


@njit(cache=True, inline="always")
def _meets(a, b, c, d, x0, x1, y0, y1, z0, z1):
    """Whether some point (x, y, z) of the box [x0, x1] x [y0, y1] x [z0, z1] (0 <= z0 <= z1) has its
    direction in the bin a <= x / z <= b, c <= y / z <= d (bounds may be infinite): each ratio bound is
    a linear condition on z, so the depths that qualify are an interval; z = 0 stands for its limit
    (x = y = 0 there).  The bounding rectangle of a cell's ratios (:func:`_ratio_range`) is much wider
    than the cell's directions for a cell beside the face's plane (its ratios are unbounded); this
    keeps such a cell from marking every bin of that rectangle."""
    lo, hi = z0, z1
    for (p, q, u0, u1) in ((a, b, x0, x1), (c, d, y0, y1)):
        # p z <= u1: z <= u1 / p (p > 0), z >= u1 / p (p < 0), u1 >= 0 (p = 0); p = -inf: always
        if p > -np.inf:
            if p > 0.0:
                hi = min(hi, u1 / p)
            elif p < 0.0:
                lo = max(lo, u1 / p)
            elif u1 < 0.0:
                return False
        # q z >= u0: z >= u0 / q (q > 0), z <= u0 / q (q < 0), u0 <= 0 (q = 0); q = +inf: always
        if q < np.inf:
            if q > 0.0:
                lo = max(lo, u0 / q)
            elif q < 0.0:
                hi = min(hi, u0 / q)
            elif u0 > 0.0:
                return False
    return lo <= hi


@njit(cache=True)
def _tables(cells, occ_mod, occ_face, nb, words, marks, depth, order, sure, far):
    """Fill marks and depth; ``order`` (6, N): the cells by depth along each face direction
    (nearest first), so that a bin whose depth is already no deeper than a cell's nearest point
    skips that cell's corner rays (they cannot lower it: the same minimum, less work)."""
    O, N = occ_mod.shape[0], cells.shape[0]
    full = nb * nb
    one = np.uint64(1)
    edge = np.empty(nb + 1)                             # bin edges as ratios (+-inf at the ends)
    for i in range(nb + 1):
        sq = 2.0 * i / nb - 1.0
        edge[i] = -np.inf if i == 0 else (np.inf if i == nb else sq / (1.0 - abs(sq)))
    for o in range(O):
        m, f = occ_mod[o], occ_face[o]
        ax = f >> 1
        lx, ly = (ax + 1) % 3, (ax + 2) % 3
        forward = (f & 1) == 1
        plane = cells[m, ax] + 1 if forward else cells[m, ax]
        px, py = cells[m, lx] + 0.5, cells[m, ly] + 0.5
        marked = 0
        for jj in range(N):
            j = order[f, jj]
            if forward:
                z0 = float(cells[j, ax] - plane)
            else:
                z0 = float(plane - cells[j, ax] - 1)
            if z0 + 1.0 <= 0.0:
                continue                                # wholly behind the plane
            x0 = cells[j, lx] - px
            y0 = cells[j, ly] - py
            # might block: the cube widened by eps
            z0e = max(z0 - _EPS, 0.0)
            z1e = z0 + 1.0 + _EPS
            tx0, tx1 = _ratio_range(x0 - _EPS, x0 + 1.0 + _EPS, z0e, z1e)
            ty0, ty1 = _ratio_range(y0 - _EPS, y0 + 1.0 + _EPS, z0e, z1e)
            bx0, bx1 = _bin(_squash(tx0) - _EPS, nb), _bin(_squash(tx1) + _EPS, nb)
            by0, by1 = _bin(_squash(ty0) - _EPS, nb), _bin(_squash(ty1) + _EPS, nb)
            for by in range(by0, by1 + 1):
                for bx in range(bx0, bx1 + 1):
                    if z0 <= 0.0 and not _meets(edge[bx] - _EPS, edge[bx + 1] + _EPS, edge[by] - _EPS, edge[by + 1] + _EPS,
                                                x0 - _EPS, x0 + 1.0 + _EPS, y0 - _EPS, y0 + 1.0 + _EPS, z0e, z1e):
                        continue                        # a cell beside the plane: only the bins its directions reach
                    k = by * nb + bx
                    w = marks[o, k >> 6]
                    bit = one << np.uint64(k & 63)
                    if not (w & bit):
                        marks[o, k >> 6] = w | bit
                        marked += 1
                    # surely blocked beyond some depth: every ray of the bin (its four corner
                    # rays: the directions that meet a box are convex) meets the cube shrunk by eps
                    if bx == 0 or by == 0 or bx == nb - 1 or by == nb - 1:
                        continue                        # unbounded bins
                    cur = depth[o, k]
                    if max(z0, 0.0) >= cur:
                        continue                        # every threshold of this cell is >= its depth
                    zmax = 0.0
                    for c4 in range(4):
                        ze = _entry_depth(edge[bx + (c4 & 1)], edge[by + (c4 >> 1)], x0 + _EPS, x0 + 1.0 - _EPS,
                                          y0 + _EPS, y0 + 1.0 - _EPS, max(z0, 0.0) + _EPS, z0 + 1.0 - _EPS)
                        zmax = max(zmax, ze)
                        if zmax >= cur:
                            break                       # cannot lower the depth (zmax only grows)
                    # stored as float32, rounded up (a larger threshold is still safe)
                    zs = np.float32(zmax * (1.0 + 1e-6) + 1e-6)
                    if zs < depth[o, k]:
                        depth[o, k] = zs
        top = 0.0                                       # the sure bins and the far depth
        for k in range(full):
            if depth[o, k] < np.inf:
                sure[o, k >> 6] |= one << np.uint64(k & 63)
                top = max(top, np.float64(depth[o, k]) + _EPS)
        far[o] = top
    return marked == full


def visibility_tables(cells: np.ndarray, occ_mod: np.ndarray, occ_face: np.ndarray):
    """(marks (O, words(B)) uint64, sure (O, words(B)) uint64, far (O,) float64, depth (O, B^2)
    float32), B the finest of ``BIN_CHOICES`` that fits in ``MAX_TABLE_BYTES`` (the kernels read B
    from ``depth.shape``): bit by * B + bx of face o set in ``marks`` where a ray in that bin might be
    blocked; depth[o, k]: a goal deeper than this along the face's normal is surely blocked in bin k
    (+inf: never sure); ``sure`` marks the bins with a finite depth and far[o] is the largest
    depth[o, k] + 1e-9 over them (0 without any: a goal deeper than far[o] is blocked in every sure
    bin, computed as the kernels compare, in float64).  Marks, sure and depth are (O, 0) (no tables:
    every sight line traced) above ``MAX_PAIRS`` face-cell pairs or when no choice fits."""
    O = len(occ_mod)
    fits = [b for b in BIN_CHOICES if table_bytes(O, b) <= MAX_TABLE_BYTES]
    if O == 0 or O * len(cells) > MAX_PAIRS or not fits:
        none = np.zeros((O, 0), np.uint64)
        return none, none.copy(), np.zeros(O), np.zeros((O, 0), np.float32)
    B = fits[0]
    marks = np.zeros((O, words(B)), np.uint64)
    depth = np.full((O, B * B), np.inf, np.float32)
    cells = np.ascontiguousarray(cells, np.int64)
    order = np.empty((6, len(cells)), np.int64)
    for f in range(6):
        up = np.argsort(cells[:, f >> 1], kind="stable")
        order[f] = up if f & 1 else up[::-1]
    sure, far = np.zeros_like(marks), np.zeros(O)
    _tables(cells, np.ascontiguousarray(occ_mod, np.int64), np.ascontiguousarray(occ_face, np.int64), B, words(B),
            marks, depth, order, sure, far)
    return marks, sure, far, depth
