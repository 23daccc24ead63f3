"""The engine's compiled kernels (Numba): one trial loop per kind of controller.

Every supported configuration runs here: box robots and any face-connected shape in
2D and 3D, Boolean controllers (noise-free or noisy) and the centralized controller,
with or without a strided trajectory recording.  The inputs are the named structures
of :mod:`mhpsim.engine.plan` (namedtuples of arrays and scalars); each array's shape
is in that module's docstrings.  The NumPy code in :mod:`mhpsim.engine.oracle` is the
independent definition the tests hold this file to.

Each physical law has one definition here (docs/model.md):

* random numbers: :func:`mix`, :func:`stream_key`, :func:`uniform` (SplitMix64, the
  same function as :mod:`mhpsim.engine.rng`, which the oracle uses);
* drag: :func:`drag_wrench` on the robot's outer faces grouped into rectangles, each
  summed in closed form (prefix power sums; only rows the zero line of u.n crosses
  are summed one by one), docs/model.md "Drag";
* integration: :func:`integrate` (semi-implicit Euler, docs/model.md "Time stepping");
* contact distance: :func:`goal_distance_near` / :func:`goal_distance_far`;
* goal sensing: :func:`class_inputs` (the half-space test per plane rank; a box is the
  case of one plane per side) and :func:`sight_blocked` (voxel traversal, only for
  the faces that can be occluded at all);
* wired-OR lines and pumps: :func:`boolean_control` (per contact class, with per-module
  exceptions for occluded or noisy modules);
* centralized allocation: :func:`central_control`.

Every trial's arithmetic is its own, so results do not depend on batch size, threads
or order.
"""
from __future__ import annotations

import math

import numpy as np
from mhpsim.engine.jit import bits_float, float_bits, njit, trailing_zeros

from mhpsim.engine import inline_copy
from mhpsim.engine.rng import ACTUATION, GOAL, HELD_ACTUATION, HELD_SENSOR_GROUPED, SENSOR_GROUPED

inline_copy.install()       # compile time only: Numba's inliner without its quadratic copy (that module)

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_U30, _U27, _U31, _U11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0
#: status codes of a trial
OK, NON_FINITE, NO_TWIST = 0, 1, 2
#: noise models (:data:`mhpsim.engine.plan.NOISE_CODES`)
REPLACE, FLIP, HELD, BURST = 0, 1, 2, 3
#: sight-line verdicts of the direction tables (:func:`sight_table`)
CLEAR, BLOCKED, UNDECIDED = 0, 1, 2
#: goal motion kinds (:data:`mhpsim.model.goal.CODES`)
STATIC, LINEAR, CIRCLE, RANDOM_WALK, WAYPOINTS = 0, 1, 2, 3, 4


# ---------------------------------------------------------------- random numbers
@njit(cache=True, inline="always")
def mix(z):
    """SplitMix64 output function of z + golden (as :func:`mhpsim.engine.rng._mix`)."""
    z = z + _GOLDEN
    z = (z ^ (z >> _U30)) * _M1
    z = (z ^ (z >> _U27)) * _M2
    return z ^ (z >> _U31)


@njit(cache=True, inline="always")
def stream_key(seed, trial, step, stream):
    k = mix(np.uint64(seed))
    k = mix(k ^ np.uint64(trial))
    k = mix(k ^ np.uint64(step))
    return mix(k ^ np.uint64(stream))


@njit(cache=True, inline="always")
def uniform(key, e):
    """Element e of a stream (as :func:`mhpsim.engine.rng.uniforms`)."""
    bits = mix(key + np.uint64(e) * _GOLDEN) >> _U11
    return float(bits) * _INV53


@njit(cache=True, inline="always")
def draw(cdf, u):
    """Smallest i with u < cdf[i] (inverse CDF; the last entry is 1)."""
    lo, hi = 0, len(cdf) - 1
    while lo < hi:
        mid = (lo + hi) >> 1
        if u < cdf[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


# ---------------------------------------------------------------- drag (docs/model.md "Drag")
@njit(cache=True, inline="always")
def _start_index(t, n, above):
    """A search's first index in [0, n] from the estimate t: floor(t) + 1 (``above``) or ceil(t),
    clamped; 0 when t is not a number (0 * inf: a slope so small that its reciprocal overflows),
    so that the exact test's walk from it takes at most n steps."""
    if t >= n:
        return n
    if t >= 0.0:
        return int(t) + 1 if above else int(math.ceil(t))
    return 0


@njit(cache=True, inline="always")
def _positive_range(alpha, beta, inv, x0s, x0, sp, n):
    """[lo, hi) of the k in 0..n-1 with alpha + beta * (x0 + sp k) > 0 (x sorted, step sp);
    ``inv`` = -1 / (beta sp) (unused when beta = 0), ``x0s`` = x0 / sp.  The boundary is estimated as
    -alpha / (beta sp) - x0 / sp and then settled by that exact test, so the range is the
    test's, whatever the estimate's rounding."""
    if beta == 0.0:
        if alpha > 0.0:
            return 0, n
        return 0, 0
    return _positive_range_near(alpha, beta, _start_index(alpha * inv - x0s, n, beta > 0.0), x0, sp, n)


@njit(cache=True, inline="always")
def _positive_range_near(alpha, beta, start, x0, sp, n):
    """:func:`_positive_range` (beta != 0) searched from ``start`` in [0, n], a boundary known to be
    near (the other end of the same rows), by the same exact test."""
    k = start
    if beta > 0.0:
        while k > 0 and alpha + beta * (x0 + sp * (k - 1)) > 0.0:
            k -= 1
        while k < n and not (alpha + beta * (x0 + sp * k) > 0.0):
            k += 1
        return k, n
    while k < n and alpha + beta * (x0 + sp * k) > 0.0:
        k += 1
    while k > 0 and not (alpha + beta * (x0 + sp * (k - 1)) > 0.0):
        k -= 1
    return 0, k


@njit(cache=True, inline="always")
def _pick(a, x0, x1, x2):
    if a == 0:
        return x0
    if a == 1:
        return x1
    return x2


@njit(cache=True, internal=True)
def _moments_of(a, pa, qa, t00, t10, t01, t20, t02, t11, r0, r00, r1, r2,
                m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz):
    """The moments (m0, S1, S2) plus one group of faces' sums on axes (a, pa, qa): t_ij = sum a_f p^i q^j,
    r0 = sum a_f r_a, r00 = sum a_f r_a^2, r1 = sum a_f r_a p, r2 = sum a_f r_a q.

    The axes are always cyclic, pa = (a + 1) % 3 and qa = (a + 2) % 3 (``Drag.rects`` columns 3, 4 and the
    column directions), so one branch on a says where each sum goes; every moment gets exactly one term,
    so the order of the additions is the same whatever the branch."""
    m0 += t00
    if a == 0:          # p = y, q = z
        return (m0, s1x + r0, s1y + t10, s1z + t01, xx + r00, yy + t20, zz + t02,
                xy + r1, xz + r2, yz + t11)
    if a == 1:          # p = z, q = x
        return (m0, s1x + t01, s1y + r0, s1z + t10, xx + t02, yy + r00, zz + t20,
                xy + r2, xz + t11, yz + r1)
    # a == 2: p = x, q = y
    return (m0, s1x + t10, s1y + t01, s1z + r0, xx + t20, yy + t02, zz + r00,
            xy + t11, xz + r1, yz + r2)


@njit(cache=True, internal=True)
def _moments(a, pa, qa, ra, t00, t10, t01, t20, t02, t11, m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz):
    """:func:`_moments_of` for faces in one plane r_a = ra (a rectangle)."""
    return _moments_of(a, pa, qa, t00, t10, t01, t20, t02, t11, ra * t00, ra * ra * t00, ra * t10, ra * t01,
                       m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz)


@njit(cache=True, internal=True)
def _grid_sums(A, B, C, F0, F1, F2, F3, G0, G1, G2, G3):
    """(t00, t10, t20, t01, t11, t02): sums of (A + B y + C x) x^i y^j over a grid block from the
    power sums F_k = sum x^k of its rows' coordinates and G_k = sum y^k of its rows' positions."""
    return (A * F0 * G0 + B * F0 * G1 + C * F1 * G0,
            A * F1 * G0 + B * F1 * G1 + C * F2 * G0,
            A * F2 * G0 + B * F2 * G1 + C * F3 * G0,
            A * F0 * G1 + B * F0 * G2 + C * F1 * G1,
            A * F1 * G1 + B * F1 * G2 + C * F2 * G1,
            A * F0 * G2 + B * F0 * G3 + C * F1 * G2)


#: binomial coefficients C(n, k), n, k <= 3
_BINOMIAL = np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0], [1.0, 2.0, 1.0, 0.0], [1.0, 3.0, 3.0, 1.0]])


#: the drag scratch's layout (plan.new_drag_memo: one float array, so that it passes as one argument):
#: per direction d, the _NM integer sums (exact in floating point below 2^53) at _M_ISUM + _NM d, the moments
#: at _M_MOM + _NM d, (A, B, C, bound) at _M_REF + 4 d; the shift's scratch at _M_TMP (4 x 16); 1.0 where a
#: column has u.n > 0 at _M_IN + i.  _NM = len(plan.COLUMN_MOMENTS) (checked there)
_NM = 19
#: rows of plan.Drag.cols: p, q, then the _NM integer moments from _C_W, the ten moments about the centre of
#: mass from _C_MOM (checked in plan.new_drag_memo)
_C_W = 2
_C_MOM = _C_W + _NM
_M_ISUM = 0
_M_MOM = _M_ISUM + 6 * _NM
_M_REF = _M_MOM + 6 * _NM
_M_TMP = _M_REF + 6 * 4
_M_IN = _M_TMP + 4 * 16


@njit(cache=True, inline="always")
def _shift(buf, base, top, ex, ey, S, T):
    """buf[S + 4 a + b] (a + b <= top) = sum w (X + ex)^a (Y + ey)^b from the integer sums buf[base + .] of
    w X^i Y^j (in the order of plan.COLUMN_MOMENTS): the binomial shift along X, then along Y (T: scratch)."""
    k = base
    for n in range(top + 1):
        for i in range(n, -1, -1):
            buf[S + 4 * i + n - i] = buf[k]
            k += 1
    for j in range(top + 1):
        for a in range(top - j + 1):
            t = 0.0
            e = 1.0
            for i in range(a, -1, -1):          # C(a, i) ex^(a - i) S[i, j]
                t += _BINOMIAL[a, i] * e * buf[S + 4 * i + j]
                e *= ex
            buf[T + 4 * a + j] = t
    for a in range(top + 1):
        for b in range(top - a + 1):
            t = 0.0
            e = 1.0
            for j in range(b, -1, -1):
                t += _BINOMIAL[b, j] * e * buf[T + 4 * a + j]
                e *= ey
            buf[S + 4 * a + b] = t


@njit(cache=True, _nrt=False, internal=True)
def _refind_columns(drag, buf, d, A, B, C, scale):
    """:func:`_column_moments`' rare part (its own compiled function: it runs only when a column may have
    changed side): which columns of direction d have u.n > 0, their integer sums and moments."""
    cols = drag.cols
    cp, cq = cols[0], cols[1]
    si = _M_ISUM + _NM * d
    usi = np.uint64(si)
    lo, hi = np.uint64(drag.col_ptr[d]), np.uint64(drag.col_ptr[d + 1])
    inb = np.uint64(_M_IN)
    one = np.uint64(1)
    # 64 columns at a time: a vector loop gives their sides, which changed (bit i - base of a word) and
    # the least |u.n| so far, without a store or a branch; then exactly the columns that changed side
    # (the word's set bits, lowest first) add or remove their integer moments: the same sums in the same
    # order (integers, exact).  The least |u.n| is the least of the |u.n|'s bits (non-negative floats
    # order as their bits), an integer minimum: a float minimum by comparison was not vectorized (LLVM
    # may not reorder it).  Before, one loop found the sides and a second one, with a branch per
    # column, found the changed columns again (docs/performance.md "Drag columns found again 64 at a
    # time").  The same least value (a NaN, which the comparison skipped, counts only where every
    # |u.n| is one: then the columns are found again at the next evaluation)
    lb = float_bits(np.inf)
    changed = False
    base = lo
    while base < hi:
        end = min(base + np.uint64(64), hi)
        word = np.uint64(0)
        for i in range(base, end):
            un = A + B * cq[i] + C * cp[i]
            word |= np.uint64((un > 0.0) != (buf[inb + i] != 0.0)) << (i - base)
            b = float_bits(abs(un))
            lb = b if b < lb else lb
        while word != np.uint64(0):
            i = base + trailing_zeros(word)
            word &= word - one
            changed = True
            now = buf[inb + i] == 0.0
            buf[inb + i] = 1.0 if now else 0.0
            sg = 1.0 if now else -1.0
            for j in range(np.uint64(_NM)):
                buf[usi + j] += sg * cols[np.uint64(_C_W) + j, i]
        base = end
    least = bits_float(lb)
    r = _M_REF + 4 * d
    buf[r], buf[r + 1], buf[r + 2] = A, B, C
    buf[r + 3] = least - 1e-9 * scale
    if changed:
        geo = drag.col_geo
        h, dx, dy, dz = geo[d, 2], geo[d, 3], geo[d, 4], geo[d, 5]
        S0, S1, S2, T = _M_TMP, _M_TMP + 16, _M_TMP + 32, _M_TMP + 48
        _shift(buf, si, 3, -dx, -dy, S0, T)             # faces
        _shift(buf, si + 10, 2, -dx, -dy, S1, T)        # their Z
        _shift(buf, si + 16, 1, -dx, -dy, S2, T)        # their Z^2
        k = _M_MOM + _NM * d
        for kind in range(3):
            for n in range(4 - kind):
                hn = h ** (n + kind)
                for aa in range(n, -1, -1):
                    ij = 4 * aa + n - aa
                    if kind == 0:           # sum n p^a q^b
                        val = buf[S0 + ij]
                    elif kind == 1:         # sum (sum r) p^a q^b, r = h (Z - dz)
                        val = buf[S1 + ij] - dz * buf[S0 + ij]
                    else:                   # sum (sum r^2) p^a q^b
                        val = buf[S2 + ij] - 2.0 * dz * buf[S1 + ij] + dz * dz * buf[S0 + ij]
                    buf[k] = hn * val
                    k += 1


@njit(cache=True, inline="always")
def _column_moments(drag, buf, d, A, B, C):
    """Brings the moments of direction d (buf[_M_MOM + _NM d:][:_NM]) up to date: the moments about the
    centre of mass, in the order of plan.COLUMN_MOMENTS, of the columns where u.n = A + B q + C p > 0.

    Which columns have u.n > 0 is found again only when it may have changed: u.n moves by at most
    |dA| + |dB| max|q| + |dC| max|p| from the (A, B, C) at which it was last found, and the bound kept with
    them is the least |u.n| there (less a margin far above rounding).  Columns that changed side add or
    remove their integer moments (exact, so the sums depend only on the set, not on the order of
    changes); the moments about the centre of mass follow from them by the binomial shift
    x = h (X - dx).  So the result is a function of (A, B, C) alone."""
    r, lim = _M_REF + 4 * d, drag.col_geo[d]           # lim[0], lim[1]: max |p|, max |q|
    scale = abs(A) + abs(B) * lim[1] + abs(C) * lim[0]
    moved = abs(A - buf[r]) + abs(B - buf[r + 1]) * lim[1] + abs(C - buf[r + 2]) * lim[0]
    # moved == 0: the (A, B, C) at which the columns were found (or the empty start, u.n = 0 everywhere:
    # a 2D robot's faces across its plane), so the same columns
    if moved != 0.0 and not (moved + 1e-9 * scale < buf[r + 3]):
        _refind_columns(drag, buf, d, A, B, C, scale)


@njit(cache=True, inline="always")
def _column_terms(cm, i, un, t00, t10, t01, t20, t02, t11, r0, r00, r1, r2):
    """The direct column sums with column i's u.n (> 0) times its ten moments about the centre of
    mass (``Drag.cols`` rows from :data:`_C_MOM`) added."""
    mo = _C_MOM
    return (t00 + un * cm[mo, i], t10 + un * cm[mo + 1, i], t01 + un * cm[mo + 2, i], t20 + un * cm[mo + 3, i],
            t02 + un * cm[mo + 4, i], t11 + un * cm[mo + 5, i], r0 + un * cm[mo + 6, i], r00 + un * cm[mo + 7, i],
            r1 + un * cm[mo + 8, i], r2 + un * cm[mo + 9, i])


@njit(cache=True, inline="always")
def _paired_columns(cm, lo, hi, lo2, a, pa, qa, A, B, C, m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz):
    """The direct column sums of direction d (columns lo..hi) and of the opposite direction (the
    same columns from lo2), u.n of the latter being exactly -u.n: the same sums, term for term in
    the same order, as two passes of :func:`drag_wrench`'s direct loop, then their moments (d first)."""
    cp, cq = cm[0], cm[1]
    t00 = t10 = t01 = t20 = t02 = t11 = r0 = r00 = r1 = r2 = 0.0
    e00 = e10 = e01 = e20 = e02 = e11 = f0 = f00 = f1 = f2 = 0.0
    for i in range(lo, hi):
        un = A + B * cq[i] + C * cp[i]
        if un > 0.0:
            t00, t10, t01, t20, t02, t11, r0, r00, r1, r2 = _column_terms(
                cm, i, un, t00, t10, t01, t20, t02, t11, r0, r00, r1, r2)
        elif un < 0.0:
            e00, e10, e01, e20, e02, e11, f0, f00, f1, f2 = _column_terms(
                cm, lo2 + i - lo, -un, e00, e10, e01, e20, e02, e11, f0, f00, f1, f2)
    m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz = _moments_of(
        a, pa, qa, t00, t10, t01, t20, t02, t11, r0, r00, r1, r2, m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz)
    return _moments_of(a, pa, qa, e00, e10, e01, e20, e02, e11, f0, f00, f1, f2,
                       m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz)


@njit(cache=True, inline="always")
def _rect_sums(drag, v0, v1, v2, w0, w1, w2):
    """The moments (m0, S1x, S1y, S1z, S2xx, S2yy, S2zz, S2xy, S2xz, S2yz), without the factor
    ``drag.dcoef``, of the faces of the rectangles ``drag.rects`` (:func:`drag_wrench`)."""
    rects, pre = drag.rects, drag.pre
    m0 = 0.0
    s1x = s1y = s1z = 0.0
    xx = yy = zz = xy = xz = yz = 0.0
    for s in range(rects.shape[0]):
        twin = int(rects[s, 11])
        if twin == -2:
            continue                                    # summed with the rectangle it twins
        a = int(rects[s, 0])
        sg = rects[s, 1]
        ra = rects[s, 2]
        pa = int(rects[s, 3])
        qa = int(rects[s, 4])
        sp = rects[s, 7]
        # u.n = sg * (v_a + w_pa r_qa - w_qa r_pa): slope in q is sg w_pa, in p is -sg w_qa
        A = sg * _pick(a, v0, v1, v2)
        B = sg * _pick(pa, w0, w1, w2)
        C = -sg * _pick(qa, w0, w1, w2)
        if rects[s, 9] == 1.0 and rects[s, 10] == 1.0:       # a single face: its own terms
            pp, qq = rects[s, 5], rects[s, 6]
            un = A + B * qq + C * pp
            if not un > 0.0:
                continue
            m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz = _moments(
                a, pa, qa, ra, un, un * pp, un * qq, un * pp * pp, un * qq * qq, un * pp * qq,
                m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz)
            continue
        swap = abs(C) > abs(B)
        # rows run along the "row" axis (coordinate x, slope Cr); rows are indexed by y (slope Br)
        if swap:
            xi, yi = 1, 0
            Br, Cr = C, B
        else:
            xi, yi = 0, 1
            Br, Cr = B, C
        x0 = rects[s, 5 + xi]
        y0 = rects[s, 5 + yi]
        nx = int(rects[s, 9 + xi])
        ny = int(rects[s, 9 + yi])
        xl = x0 + sp * (nx - 1)
        yl = y0 + sp * (ny - 1)
        # u is linear: its extremes over the rectangle are at the corners.  Clearly one sign
        # everywhere (a margin far above rounding): the whole rectangle or none of it, no search
        cx0, cxl, cy0, cyl = Cr * x0, Cr * xl, Br * y0, Br * yl
        umax = A + max(cx0, cxl) + max(cy0, cyl)
        umin = A + min(cx0, cxl) + min(cy0, cyl)
        margin = 1e-9 * (abs(A) + max(abs(cx0), abs(cxl)) + max(abs(cy0), abs(cyl)))
        F0, F1, F2, F3 = pre[s, xi, 0, nx], pre[s, xi, 1, nx], pre[s, xi, 2, nx], pre[s, xi, 3, nx]
        t00 = t10 = t01 = t20 = t02 = t11 = 0.0
        # 0: none of it positive, 1: all of it, 2: part
        part_sign = 0 if umax < -margin else (1 if umin > margin else 2)
        if part_sign == 1:
            G0, G1, G2, G3 = pre[s, yi, 0, ny], pre[s, yi, 1, ny], pre[s, yi, 2, ny], pre[s, yi, 3, ny]
            t00, t10, t20, t01, t11, t02 = _grid_sums(A, Br, Cr, F0, F1, F2, F3, G0, G1, G2, G3)
        elif part_sign == 2:
            # rows wholly positive: both ends positive; any positive: either end
            ib = -rects[s, 8] / Br if Br != 0.0 else 0.0
            y0s = y0 * rects[s, 8]
            lo1, hi1 = _positive_range(A + cx0, Br, ib, y0s, y0, sp, ny)
            lo2, hi2 = _positive_range_near(A + cxl, Br, lo1 if Br > 0.0 else hi1, y0, sp, ny)
            flo, fhi = max(lo1, lo2), min(hi1, hi2)
            alo, ahi = min(lo1, lo2), max(hi1, hi2)
            if lo1 == hi1:
                alo, ahi = lo2, hi2
            elif lo2 == hi2:
                alo, ahi = lo1, hi1
            if fhi > flo:
                Q0 = pre[s, yi, 0, fhi] - pre[s, yi, 0, flo]
                Q1 = pre[s, yi, 1, fhi] - pre[s, yi, 1, flo]
                Q2 = pre[s, yi, 2, fhi] - pre[s, yi, 2, flo]
                Q3 = pre[s, yi, 3, fhi] - pre[s, yi, 3, flo]
                t00, t10, t20, t01, t11, t02 = _grid_sums(A, Br, Cr, F0, F1, F2, F3, Q0, Q1, Q2, Q3)
            if fhi > flo:       # crossed rows lie on either side of the wholly positive block
                r_a, r_b, r_c, r_d = alo, flo, fhi, ahi
            else:
                r_a, r_b, r_c, r_d = alo, ahi, ahi, ahi
            # a crossed row's positive part: its boundary estimated without a division, then settled
            # by the exact test of _positive_range
            rising = Cr > 0.0
            inv = -rects[s, 8] / Cr if (r_b > r_a or r_d > r_c) else 0.0
            xs = x0 * rects[s, 8]
            for part in range(2):
                k0, k1 = (r_a, r_b) if part == 0 else (r_c, r_d)
                for k in range(k0, k1):
                    y = y0 + sp * k
                    u0 = A + Br * y
                    lo, hi = _positive_range_near(u0, Cr, _start_index(u0 * inv - xs, nx, rising), x0, sp, nx)
                    if hi <= lo:
                        continue
                    P0 = pre[s, xi, 0, hi] - pre[s, xi, 0, lo]
                    P1 = pre[s, xi, 1, hi] - pre[s, xi, 1, lo]
                    P2 = pre[s, xi, 2, hi] - pre[s, xi, 2, lo]
                    P3 = pre[s, xi, 3, hi] - pre[s, xi, 3, lo]
                    r00 = u0 * P0 + Cr * P1
                    r10 = u0 * P1 + Cr * P2
                    r20 = u0 * P2 + Cr * P3
                    t00 += r00
                    t10 += r10
                    t20 += r20
                    t01 += y * r00
                    t11 += y * r10
                    t02 += y * y * r00
        if twin >= 0:
            # the twin's u is -u here: its positive part is where u < 0, its sums -(whole - ours)
            if part_sign == 1:
                w00 = w10 = w01 = w20 = w02 = w11 = 0.0
            else:
                G0, G1, G2, G3 = pre[s, yi, 0, ny], pre[s, yi, 1, ny], pre[s, yi, 2, ny], pre[s, yi, 3, ny]
                g00, g10, g20, g01, g11, g02 = _grid_sums(A, Br, Cr, F0, F1, F2, F3, G0, G1, G2, G3)
                w00, w10, w20, w01, w11, w02 = t00 - g00, t10 - g10, t20 - g20, t01 - g01, t11 - g11, t02 - g02
            if swap:
                w10, w01 = w01, w10
                w20, w02 = w02, w20
            m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz = _moments(
                a, pa, qa, rects[twin, 2], w00, w10, w01, w20, w02, w11, m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz)
        if part_sign == 0:
            continue
        if swap:        # back to (p, q): x was q, y was p
            t10, t01 = t01, t10
            t20, t02 = t02, t20
        m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz = _moments(
            a, pa, qa, ra, t00, t10, t01, t20, t02, t11, m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz)
    return m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz


@njit(cache=True, inline="always")
def _column_sums(drag, memo, v0, v1, v2, w0, w1, w2, m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz):
    """The moments with those of the faces of the columns (``drag.cols``) added (:func:`drag_wrench`)."""
    # the faces of small rectangles (non-box robots), by column (the faces on one line along the
    # normal, where u.n is the same), one direction at a time: every moment is linear in (A, B, C) with
    # the moments of the columns where u.n > 0 -- summed column by column (few columns) or kept per
    # direction (_column_moments)
    cptr = drag.col_ptr
    for d in range(6):
        if cptr[d + 1] == cptr[d]:
            continue
        a = d >> 1
        pa, qa = (a + 1) % 3, (a + 2) % 3
        sg = 1.0 if d & 1 else -1.0
        A = sg * _pick(a, v0, v1, v2)
        B = sg * _pick(pa, w0, w1, w2)
        C = -sg * _pick(qa, w0, w1, w2)
        if drag.col_direct and drag.col_geo[d, 6] == 1.0:
            if d & 1:
                continue                                # summed with direction d - 1
            # both directions of the axis in one pass: the same columns, u.n exactly negated on the
            # opposite one (A, B, C all change sign), each direction's sums in its own order as below
            m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz = _paired_columns(
                drag.cols, cptr[d], cptr[d + 1], cptr[d + 1], a, pa, qa, A, B, C,
                m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz)
            continue
        if drag.col_direct:
            cm = drag.cols
            cp, cq = cm[0], cm[1]
            t00 = t10 = t01 = t20 = t02 = t11 = r0 = r00 = r1 = r2 = 0.0
            for i in range(cptr[d], cptr[d + 1]):
                un = A + B * cq[i] + C * cp[i]
                if un > 0.0:
                    t00, t10, t01, t20, t02, t11, r0, r00, r1, r2 = _column_terms(
                        cm, i, un, t00, t10, t01, t20, t02, t11, r0, r00, r1, r2)
            m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz = _moments_of(
                a, pa, qa, t00, t10, t01, t20, t02, t11, r0, r00, r1, r2,
                m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz)
            continue
        _column_moments(drag, memo, d, A, B, C)
        F = memo[_M_MOM + _NM * d:_M_MOM + _NM * (d + 1)]
        m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz = _moments_of(
            a, pa, qa,
            A * F[0] + B * F[2] + C * F[1],             # t00 = sum u.n+ w0
            A * F[1] + B * F[4] + C * F[3],             # t10 = sum u.n+ w0 p
            A * F[2] + B * F[5] + C * F[4],             # t01 = sum u.n+ w0 q
            A * F[3] + B * F[7] + C * F[6],             # t20
            A * F[5] + B * F[9] + C * F[8],             # t02
            A * F[4] + B * F[8] + C * F[7],             # t11
            A * F[10] + B * F[12] + C * F[11],          # r0 = sum u.n+ r_a
            A * F[16] + B * F[18] + C * F[17],          # r00 = sum u.n+ r_a^2
            A * F[11] + B * F[14] + C * F[13],          # r1 = sum u.n+ r_a p
            A * F[12] + B * F[15] + C * F[14],          # r2 = sum u.n+ r_a q
            m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz)
    return m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz


@njit(cache=True, inline="always")
def _wrench_of(drag, v0, v1, v2, w0, w1, w2, m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz):
    """The drag wrench (f1, f2, f3, t1, t2, t3) from the moments (:func:`drag_wrench`)."""
    dc = drag.dcoef
    s0 = dc * m0
    s1x, s1y, s1z = dc * s1x, dc * s1y, dc * s1z
    xx, yy, zz, xy, xz, yz = dc * xx, dc * yy, dc * zz, dc * xy, dc * xz, dc * yz
    trace = xx + yy + zz
    return (s0 * v0 + (w1 * s1z - w2 * s1y),
            s0 * v1 + (w2 * s1x - w0 * s1z),
            s0 * v2 + (w0 * s1y - w1 * s1x),
            (s1y * v2 - s1z * v1) + trace * w0 - (xx * w0 + xy * w1 + xz * w2),
            (s1z * v0 - s1x * v2) + trace * w1 - (xy * w0 + yy * w1 + yz * w2),
            (s1x * v1 - s1y * v0) + trace * w2 - (xz * w0 + yz * w1 + zz * w2))


@njit(cache=True, _nrt=False)
def drag_wrench(drag, memo, v0, v1, v2, w0, w1, w2):
    """Body-frame drag wrench (f1, f2, f3, t1, t2, t3) for body-frame v, w; ``memo`` the thread's scratch
    (:func:`mhpsim.engine.plan.new_drag_memo`; it changes no result).

    F_f = -1/2 rho c_d A (u_f . n_f)+ u_f at every outer face f (docs/model.md "Drag"),
    summed as moments: with a_f = -1/2 rho c_d A max(u_f . n_f, 0), S0 = sum a_f,
    S1 = sum a_f r_f, S2 = sum a_f r_f r_f^T, the force is S0 v + w x S1 and the torque
    S1 x v + w tr(S2) - S2 w.  The faces come in rectangles (``drag.rects`` (R, 12):
    axis a, sign, plane coordinate r_a, p axis (a + 1) % 3, q axis (a + 2) % 3, p0, q0,
    spacing, 1 / spacing, n_p, n_q, twin; ``drag.pre`` (R, 2, 4, nmax + 1): prefix power
    sums of the p and q coordinates); on a rectangle u.n = A + B q + C p is linear, so each
    moment is a sum of a linear function times low powers over the part of the grid
    where it is positive: whole rows at once from prefix sums, crossed rows (at most
    n - 1) one by one.  A rectangle's *twin* (column 11: its index, or -1; -2 marks the
    twin itself) is the rectangle of the same grid facing the other way (a box's opposite
    sides): there u.n is exactly the negative, so its positive part is the rest of the
    grid and its sums are the whole grid's minus this one's, negated.  Non-box robots' small
    rectangles come as columns of faces instead (:func:`mhpsim.engine.plan.drag_columns`), whose
    moments are linear in the twist for a given set of columns with u.n > 0 (:func:`_column_moments`).
    Nothing is allocated.
    """
    m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz = _rect_sums(drag, v0, v1, v2, w0, w1, w2)
    m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz = _column_sums(drag, memo, v0, v1, v2, w0, w1, w2,
                                                             m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz)
    return _wrench_of(drag, v0, v1, v2, w0, w1, w2, m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz)


@njit(cache=True, _nrt=False)
def box_drag_wrench(drag, memo, v0, v1, v2, w0, w1, w2):
    """:func:`drag_wrench` for a robot without columns (``drag.col_ptr[6] == 0``: every box), the same
    sums in the same order (the column pass adds nothing there): a function of its own so that a box's
    run compiles none of the columns' code (docs/performance.md "A first run's compile time")."""
    m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz = _rect_sums(drag, v0, v1, v2, w0, w1, w2)
    return _wrench_of(drag, v0, v1, v2, w0, w1, w2, m0, s1x, s1y, s1z, xx, yy, zz, xy, xz, yz)


# ---------------------------------------------------------------- rigid body
@njit(cache=True, inline="always")
def rot_matrix(q, R):
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True, inline="always")
def apply_t(R, v, out):
    for j in range(3):
        out[j] = R[0, j] * v[0] + R[1, j] * v[1] + R[2, j] * v[2]


@njit(cache=True, inline="always")
def integrate(body, drag, memo, thrust, x, v, q, w, R, box=False):
    """One control period with the pump wrench ``thrust`` (6,) held fixed.

    ``body.nsub`` sub-steps of length h: drag from the current twist, then
    v += h R F / m;  w += h I^-1 (tau - w x I w);  x += h v;  q = normalise(q (1, h w / 2)).
    2D robots zero the out-of-plane force and torque.  ``R`` must hold R(q) on entry.
    ``box``: a constant True where the robot has no drag columns (:func:`box_drag_wrench`); Numba
    prunes the branch not taken before typing, so that caller compiles only the box's drag.
    """
    I, Iinv = body.inertia, body.inertia_inv
    h = body.h
    for i in range(body.nsub):
        if i > 0:
            rot_matrix(q, R)
        vb0 = R[0, 0] * v[0] + R[1, 0] * v[1] + R[2, 0] * v[2]
        vb1 = R[0, 1] * v[0] + R[1, 1] * v[1] + R[2, 1] * v[2]
        vb2 = R[0, 2] * v[0] + R[1, 2] * v[1] + R[2, 2] * v[2]
        w0, w1, w2 = w[0], w[1], w[2]
        if box:
            d0, d1, d2, d3, d4, d5 = box_drag_wrench(drag, memo, vb0, vb1, vb2, w0, w1, w2)
        else:
            d0, d1, d2, d3, d4, d5 = drag_wrench(drag, memo, vb0, vb1, vb2, w0, w1, w2)
        f0, f1, f2 = thrust[0] + d0, thrust[1] + d1, thrust[2] + d2
        t0, t1, t2 = thrust[3] + d3, thrust[4] + d4, thrust[5] + d5
        if body.dim == 2:
            f2 = 0.0
            t0 = 0.0
            t1 = 0.0
        hm = h * body.inv_mass
        nv0 = v[0] + hm * (R[0, 0] * f0 + R[0, 1] * f1 + R[0, 2] * f2)
        nv1 = v[1] + hm * (R[1, 0] * f0 + R[1, 1] * f1 + R[1, 2] * f2)
        nv2 = v[2] + hm * (R[2, 0] * f0 + R[2, 1] * f1 + R[2, 2] * f2)
        iw0 = w0 * I[0, 0] + w1 * I[0, 1] + w2 * I[0, 2]
        iw1 = w0 * I[1, 0] + w1 * I[1, 1] + w2 * I[1, 2]
        iw2 = w0 * I[2, 0] + w1 * I[2, 1] + w2 * I[2, 2]
        g0 = t0 - (w1 * iw2 - w2 * iw1)
        g1 = t1 - (w2 * iw0 - w0 * iw2)
        g2 = t2 - (w0 * iw1 - w1 * iw0)
        nw0 = w0 + h * (g0 * Iinv[0, 0] + g1 * Iinv[0, 1] + g2 * Iinv[0, 2])
        nw1 = w1 + h * (g0 * Iinv[1, 0] + g1 * Iinv[1, 1] + g2 * Iinv[1, 2])
        nw2 = w2 + h * (g0 * Iinv[2, 0] + g1 * Iinv[2, 1] + g2 * Iinv[2, 2])
        v[0], v[1], v[2] = nv0, nv1, nv2
        w[0], w[1], w[2] = nw0, nw1, nw2
        x[0] = x[0] + h * nv0
        x[1] = x[1] + h * nv1
        x[2] = x[2] + h * nv2
        hh = 0.5 * h
        b1, b2, b3 = hh * nw0, hh * nw1, hh * nw2
        pw, px, py, pz = q[0], q[1], q[2], q[3]
        qw = pw * 1.0 - px * b1 - py * b2 - pz * b3
        qx = pw * b1 + px * 1.0 + py * b3 - pz * b2
        qy = pw * b2 - px * b3 + py * 1.0 + pz * b1
        qz = pw * b3 + px * b2 - py * b1 + pz * 1.0
        nrm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        q[0], q[1], q[2], q[3] = qw / nrm, qx / nrm, qy / nrm, qz / nrm


# ---------------------------------------------------------------- geometry: contact and sight lines
@njit(cache=True, inline="always")
def _box_dist(lo0, lo1, lo2, hi0, hi1, hi2, g):
    d0 = max(max(lo0 - g[0], g[0] - hi0), 0.0)
    d1 = max(max(lo1 - g[1], g[1] - hi1), 0.0)
    d2 = max(max(lo2 - g[2], g[2] - hi2), 0.0)
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@njit(cache=True, inline="always")
def goal_distance_near(geom, g, radius):
    """Distance from the body-frame goal centre g (3,) to the occupied set if it is
    <= radius, else +inf.  A box: its bounding box; other shapes: the cells near g
    (:func:`_near_cells`, called only when the bounding box is within reach)."""
    lo, hi = geom.lo, geom.hi
    d = _box_dist(lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], g)
    if geom.is_box or d > radius:
        return d if d <= radius else np.inf
    return _near_cells(geom.grid, geom.com_lattice, geom.module_size, g, radius)


@njit(cache=True, _nrt=False, internal=True)
def _near_cells(grid, com_lattice, s, g, radius):
    """:func:`goal_distance_near` for a shape whose bounding box is within reach: the least distance
    from g to the occupied cells of ``grid`` near it (their own boxes), if <= radius, else +inf.
    Given only the arrays it reads (docs/performance.md "Calls")."""
    rl = radius / s
    best = np.inf
    g0, g1, g2 = g[0] / s + com_lattice[0], g[1] / s + com_lattice[1], g[2] / s + com_lattice[2]
    e0, e1, e2 = grid.shape
    for a in range(max(int(math.floor(g0 - rl)) - 1, 0), min(int(math.floor(g0 + rl)), e0 - 1) + 1):
        for b in range(max(int(math.floor(g1 - rl)) - 1, 0), min(int(math.floor(g1 + rl)), e1 - 1) + 1):
            for c in range(max(int(math.floor(g2 - rl)) - 1, 0), min(int(math.floor(g2 + rl)), e2 - 1) + 1):
                if grid[a, b, c]:
                    l0 = (a - com_lattice[0]) * s
                    l1 = (b - com_lattice[1]) * s
                    l2 = (c - com_lattice[2]) * s
                    dd = _box_dist(l0, l1, l2, l0 + s, l1 + s, l2 + s, g)
                    if dd < best:
                        best = dd
    return best if best <= radius else np.inf


@njit(cache=True, _nrt=False)
def goal_distance_far(geom, g):
    """Distance from g (3,) to the occupied set (every outer cell; used once per trial)."""
    lo, hi = geom.lo, geom.hi
    if geom.is_box:
        return _box_dist(lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], g)
    s = geom.module_size
    best = np.inf
    for i in range(geom.outer_cells.shape[0]):
        l0 = (geom.outer_cells[i, 0] - geom.com_lattice[0]) * s
        l1 = (geom.outer_cells[i, 1] - geom.com_lattice[1]) * s
        l2 = (geom.outer_cells[i, 2] - geom.com_lattice[2]) * s
        dd = _box_dist(l0, l1, l2, l0 + s, l1 + s, l2 + s, g)
        if dd < best:
            best = dd
    return best


@njit(cache=True, inline="always")
def _axis_start(c, n, gl):
    """Voxel-traversal set-up along one axis: (first cell, step, 1/|d|, t of the next boundary)."""
    p = c + 0.5 + 0.5 * n
    cur = c + n
    d = gl - p
    if d > 0:
        return cur, 1, 1.0 / d, (cur + 1 - p) / d
    if d < 0:
        return cur, -1, -1.0 / d, (cur - p) / d
    return cur, 0, np.inf, np.inf


#: bits of each coordinate in a cell word (:func:`cell_word`): the grid of a robot of at most
#: ``MAX_MODULES`` (10^6) modules is under 2^21 cells along every axis
CELL_BITS = 21


@njit(cache=True, inline="always")
def cell_word(a, b, c):
    """The grid cell (a, b, c) (each in [0, 2^21)) as one word a << 42 | b << 21 | c: the witness that
    :func:`segment_meets_cell` reads back by shifts (a flat index took two integer divisions)."""
    return (np.int64(a) << 42) | (np.int64(b) << 21) | np.int64(c)


@njit(cache=True, _nrt=False)
def sight_blocked(grid, cell, face, gl):
    """The first occupied cell (a, b, c) of the occupancy ``grid`` (``Geometry.grid``) that the
    segment from the sensor of (cell (3,), face 0..5) to the goal gl (3,), lattice units, meets, as
    one word a << 42 | b << 21 | c (:func:`cell_word`), or -1: a voxel traversal (Amanatides & Woo
    1987) from the cell the face opens onto.  Given the grid alone: a call passes every word of its
    arguments."""
    ax_f = face >> 1
    sgn = 1 if face & 1 else -1
    c0, s0, i0, t0 = _axis_start(cell[0], sgn if ax_f == 0 else 0, gl[0])
    c1, s1, i1, t1 = _axis_start(cell[1], sgn if ax_f == 1 else 0, gl[1])
    c2, s2, i2, t2 = _axis_start(cell[2], sgn if ax_f == 2 else 0, gl[2])
    e0, e1, e2 = grid.shape
    for _ in range(e0 + e1 + e2 + 3):
        if not (0 <= c0 < e0 and 0 <= c1 < e1 and 0 <= c2 < e2):
            return -1
        if grid[c0, c1, c2]:
            return cell_word(c0, c1, c2)
        # step along the axis whose boundary comes first (ties: the lowest axis)
        if t0 <= t1 and t0 <= t2:
            if t0 > 1.0:
                return -1
            c0 += s0
            t0 += i0
        elif t1 <= t2:
            if t1 > 1.0:
                return -1
            c1 += s1
            t1 += i1
        else:
            if t2 > 1.0:
                return -1
            c2 += s2
            t2 += i2
    return -1


@njit(cache=True, inline="always")
def sight_table(sense, nb, o, z, rx, ry):
    """Whether occludable face o sees the goal by its direction table alone
    (:mod:`mhpsim.engine.visibility`): the goal at depth z along the face's normal and lateral
    offsets rx, ry from the face's centre (lattice units, axes (a + 1) % 3 and (a + 2) % 3).
    CLEAR: no cell can block any ray in that direction; BLOCKED: the goal lies beyond a cell that
    every ray of the bin meets (beyond the face's far depth: the bin's sure bit; nearer: the bin's
    own depth); UNDECIDED: the traversal decides.  ``nb``: the tables' bins per axis (from their
    shape, not a constant of :mod:`mhpsim.engine.visibility`: compiled code is cached per file)."""
    if nb == 0 or not z > 0.0:               # no tables (too large a robot), or behind
        return UNDECIDED
    return _bin_verdict(sense, o, z, _dir_bin(rx, ry, z, nb))


@njit(cache=True, inline="always")
def _bin_verdict(sense, o, z, k):
    """:func:`sight_table`'s verdict for face o, a goal at depth z > 0 in the face's bin k."""
    if (sense.occ_bins[o, k >> 6] >> np.uint64(k & 63)) & np.uint64(1) == 0:
        return CLEAR
    return _marked_verdict(sense, o, z, k)


@njit(cache=True, inline="always")
def _marked_verdict(sense, o, z, k):
    """BLOCKED or UNDECIDED for face o, a goal at depth z > 0 in its bin k, a marked bin: beyond
    the face's far depth the bin's sure bit decides, nearer the bin's own depth."""
    sure = (sense.occ_sure[o, k >> 6] >> np.uint64(k & 63)) & np.uint64(1) == 1
    return _depth_verdict(z, sense.occ_far[o], sure, sense.occ_depth[o, k])


@njit(cache=True, inline="always")
def _depth_verdict(z, far, sure, depth):
    """:func:`_marked_verdict` from the entries it reads: the face's far depth, the bin's sure bit
    and its depth."""
    if z > far:
        return BLOCKED if sure else UNDECIDED
    if z > depth + 1e-9:
        return BLOCKED
    return UNDECIDED


@njit(cache=True, inline="always")
def table_entries(sense, cand, ks, kbin, kdep, n):
    """The direction-table entries of the n candidate faces ``cand`` (occludable-face indices o) in
    their bins ``ks`` this step, into ``kbin`` (2, n) (row 0 the bin, row 1 its mark | sure << 1) and
    ``kdep`` (n,) (its depth), all by place in ``cand``, looked up only where a candidate's bin is not
    the one it was in at its last look (row 0 -1: none yet).  An entry is a function of (face, bin)
    alone, so one kept is never stale.  The tables hold 64 x 64 bins a face (17 KB: megabytes for a
    robot of a thousand modules) and the goal's direction moves little from one step to the next:
    most bins stay (on the shapes study's random-900-s9 with 3D-0SP, 4 of 462 candidates a step
    change bin).  Kept by place in the candidate list of the step's rank code (a slot of
    :func:`code_slot`), the entries are read in order, not gathered by face.  The same entries as
    reading the tables (:func:`_marked_verdict` reads them directly)."""
    one = np.uint64(1)
    for c in range(n):
        k = ks[c]
        if kbin[0, c] != k:
            o = cand[c]
            sh = np.uint64(k & 63)
            mark = (sense.occ_bins[o, k >> 6] >> sh) & one
            sure = (sense.occ_sure[o, k >> 6] >> sh) & one
            kbin[0, c] = k
            kbin[1, c] = np.int64(mark | (sure << one))
            kdep[c] = sense.occ_depth[o, k]


@njit(cache=True, inline="always")
def _dir_bin(rx, ry, z, nb):
    """The table bin (by * nb + bx) of the direction (rx, ry, z), z > 0: each lateral ratio
    squashed to s = r / (|r| + z) in (-1, 1) and cut into nb equal bins (the tables' binning,
    :mod:`mhpsim.engine.visibility`).  Branch-free, so that a loop of it compiles to vector code;
    not-a-number gives bin 0."""
    half, top = 0.5 * nb, nb - 0.5
    fx = (rx / (abs(rx) + z) + 1.0) * half
    fy = (ry / (abs(ry) + z) + 1.0) * half
    fx = min(fx if fx >= 0.0 else 0.0, top)
    fy = min(fy if fy >= 0.0 else 0.0, top)
    return np.int64(fy) * nb + np.int64(fx)


@njit(cache=True, inline="always")
def segment_meets_cell(cell, face, gl, word):
    """Whether the segment from the sensor of (cell, face) to gl (t in (0, 1]) meets the
    closed cube of the grid cell ``word`` >= 0 (:func:`cell_word`; the slab test).  Inlined;
    the cell's coordinates by shifts (from a flat index they took two unsigned integer divisions,
    and before that four signed ones: about a tenth of a 1,000-module tree's step with 3D-0SP,
    docs/performance.md "The last blocker's slab test")."""
    u, mask = np.uint64(word), np.uint64((1 << CELL_BITS) - 1)
    lo = (np.int64(u >> np.uint64(2 * CELL_BITS)), np.int64((u >> np.uint64(CELL_BITS)) & mask), np.int64(u & mask))
    ax_f = face >> 1
    sgn = 1 if face & 1 else -1
    enter, leave = -np.inf, np.inf
    for j in range(3):
        p = cell[j] + 0.5 + (0.5 * sgn if j == ax_f else 0.0)
        d = gl[j] - p
        if d == 0.0:
            if p < lo[j] or p > lo[j] + 1:
                return False
            continue
        t1 = (lo[j] - p) / d
        t2 = (lo[j] + 1 - p) / d
        enter = max(enter, min(t1, t2))
        leave = min(leave, max(t1, t2))
    return enter <= leave and leave > 0.0 and enter <= 1.0


# ---------------------------------------------------------------- goal sensing per contact class
@njit(cache=True, inline="always")
def plane_ranks(sense, g, ranks):
    """ranks[i] = number of face planes of direction i that the goal is strictly in
    front of (the planes are sorted by offset); returns the mixed-radix rank code."""
    code = np.int64(0)
    for i in range(sense.nf):
        a = i >> 1
        gn = g[a] if i & 1 else -g[a]
        r = 0
        for j in range(sense.n_planes[i]):
            if gn > sense.planes[i, j]:
                r = j + 1
            else:
                break
        ranks[i] = r
        code += r * sense.rank_stride[i]
    return code


@njit(cache=True, inline="always")
def class_inputs(sense, ranks, cls_idx):
    """cls_idx[k] = c code | d code << nf of contact class k for plane ranks (nf,)."""
    nf = sense.nf
    for k in range(sense.cls_code.shape[0]):
        d = 0
        for i in range(nf):
            if sense.cls_plane[k, i] < ranks[i]:
                d |= 1 << i
        cls_idx[k] = sense.cls_code[k] | (d << nf)


@njit(cache=True, inline="always")
def code_slot(lru, code):
    """(slot, hit): the slot of a small least-recently-used cache keyed by rank code that holds
    ``code``, or (hit False) the least recently used slot, now keyed by ``code`` for the caller to
    fill (``code`` < 0: filled but never found).  ``lru`` (2, S + 1) int64: row 0 each slot's code
    (-1: empty), row 1 its last use, ``lru[1, S]`` the clock.  The rank code of a robot heading for
    its goal flickers between a few values as the goal's lateral coordinates cross the robot's face
    planes: on the shapes study's random-1000-s10 with 3D-0SP, 28% of the steps change the code, and
    4 slots miss 72 of its 7,163 changes (docs/performance.md)."""
    S = lru.shape[1] - 1
    t = lru[1, S] + 1
    lru[1, S] = t
    old = 0
    for s in range(S):
        if code >= 0 and lru[0, s] == code:
            lru[1, s] = t
            return s, True
        if lru[1, s] < lru[1, old]:
            old = s
    lru[0, old] = code
    lru[1, old] = t
    return old, False


@njit(cache=True, inline="always")
def kept_class_inputs(sense, work, code):
    """:func:`class_inputs` into ``work.cls_idx`` for the rank code ``code`` of ``work.ranks``, kept
    for the last few codes (``work.cls_keep`` (S, K) by :func:`code_slot` of ``work.cls_lru``): a
    function of the code alone."""
    s, hit = code_slot(work.cls_lru, code)
    keep, cls_idx = work.cls_keep[s], work.cls_idx
    if hit:
        for k in range(cls_idx.shape[0]):
            cls_idx[k] = keep[k]
    else:
        class_inputs(sense, work.ranks, cls_idx)
        for k in range(cls_idx.shape[0]):
            keep[k] = cls_idx[k]


@njit(cache=True, inline="always")
def class_pumps(ctl, cls_idx, lines, cls_pmask, thrust):
    """Class pump masks (into cls_pmask) and their summed wrench (into thrust); returns the count."""
    high = lines << (2 * ctl.nf)
    t0 = t1 = t2 = t3 = t4 = t5 = 0.0
    count = 0
    for k in range(cls_idx.shape[0]):
        m = ctl.pump_table[cls_idx[k] | high]
        cls_pmask[k] = m
        for i in range(ctl.nf):
            on = (m >> i) & 1
            count += on * ctl.cls_nface[k, i]
            c = float(on)
            t0 += c * ctl.cls_wrench[k, i, 0]
            t1 += c * ctl.cls_wrench[k, i, 1]
            t2 += c * ctl.cls_wrench[k, i, 2]
            t3 += c * ctl.cls_wrench[k, i, 3]
            t4 += c * ctl.cls_wrench[k, i, 4]
            t5 += c * ctl.cls_wrench[k, i, 5]
    thrust[0], thrust[1], thrust[2], thrust[3], thrust[4], thrust[5] = t0, t1, t2, t3, t4, t5
    return count


@njit(cache=True, inline="always")
def _add_face_int(s0, s1, s2, s3, s4, s5, face_int, f, c):
    """(s0..s5) + c * face_int[:, f] (int64 sums of int32 products: |face_int| < 2^31, c in {-1, 0, 1};
    the integer twin of :func:`_add_face`, plan.exact_face_units)."""
    return (s0 + np.int64(c * face_int[0, f]), s1 + np.int64(c * face_int[1, f]), s2 + np.int64(c * face_int[2, f]),
            s3 + np.int64(c * face_int[3, f]), s4 + np.int64(c * face_int[4, f]), s5 + np.int64(c * face_int[5, f]))


@njit(cache=True, inline="always")
def _add_face(t0, t1, t2, t3, t4, t5, per_face, f, c):
    """(t0..t5) + c * per_face[f] (six scalars, kept out of memory in the callers' loops)."""
    return (t0 + c * per_face[f, 0], t1 + c * per_face[f, 1], t2 + c * per_face[f, 2],
            t3 + c * per_face[f, 3], t4 + c * per_face[f, 4], t5 + c * per_face[f, 5])


# ---------------------------------------------------------------- Boolean controllers
@njit(cache=True, inline="always")
def _lattice_goal(geom, g, gl):
    """gl (3,) = the body-frame goal g (3,) in lattice units."""
    for j in range(3):
        gl[j] = g[j] / geom.module_size + geom.com_lattice[j]


@njit(cache=True, inline="always")
def _face_table(sense, o, nb, forward, gax, glx, gly):
    """:func:`sight_table` of occludable face o for the lattice goal whose coordinates along the
    face's axis and its two lateral axes are gax, glx, gly."""
    geo = sense.occ_geo
    z = gax - geo[o, 0] if forward else geo[o, 0] - gax
    return sight_table(sense, nb, o, z, glx - geo[o, 1], gly - geo[o, 2])


@njit(cache=True, inline="always")
def _traced(sense, geom, work, o, m, f, gl):
    """CLEAR or BLOCKED by the sight line itself of occludable face o (module m, face f) to the
    lattice goal gl (3,): the cell that blocked this face last time (a slab test), else the
    traversal (which remembers the cell it finds in ``work.occ_witness``)."""
    wc = work.occ_witness[o]
    if not (wc >= 0 and segment_meets_cell(sense.cells[m], f, gl, wc)):
        wc = sight_blocked(geom.grid, sense.cells[m], f, gl)
        work.occ_witness[o] = wc
    return BLOCKED if wc >= 0 else CLEAR


@njit(cache=True, inline="always")
def sight_verdict(sense, geom, work, o, gl, nb):
    """CLEAR or BLOCKED: the sight line of occludable face o to the lattice goal gl (3,), by the
    direction table first, by :func:`_traced` where it is undecided."""
    f = sense.occ_face[o]
    ax = f >> 1
    vis = _face_table(sense, o, nb, f & 1 == 1, gl[ax], gl[(ax + 1) % 3], gl[(ax + 2) % 3])
    if vis == UNDECIDED:
        vis = _traced(sense, geom, work, o, sense.occ_mod[o], f, gl)
    return vis


@njit(cache=True, inline="always")
def _table_bins(sense):
    """The direction tables' bins per axis (0: no tables)."""
    return int(math.sqrt(sense.occ_depth.shape[1]) + 0.5)


@njit(cache=True, _nrt=False, error_model="numpy", internal=True)
def candidate_bins(cgeo, cptr, gl, zs, ks, nb, nf):
    """Pass 1 of :func:`occlusion_exceptions`, every direction: each candidate's depth z and table
    bin (z = -1: behind the face's plane, or not finite: traced), branch-free, so that it compiles
    to vector code (``error_model="numpy"`` drops the division's zero check; no division here can
    be by zero: z > 0 where the bin is used).  A function of its own for that error model, given
    only the arrays it reads: a call passes every word of every array in its arguments, and
    occlusion_exceptions, when it was the function called, was passed the whole scratch
    (docs/performance.md "Calls")."""
    for f in range(nf):
        ax = f >> 1
        sg = 1.0 if f & 1 else -1.0
        gax, glx, gly = gl[ax], gl[(ax + 1) % 3], gl[(ax + 2) % 3]
        c0, c1 = cptr[f], cptr[f + 1]
        pz, px, py = cgeo[0, c0:c1], cgeo[1, c0:c1], cgeo[2, c0:c1]
        z_f, k_f = zs[c0:c1], ks[c0:c1]
        for i in range(c1 - c0):
            z_f[i], k_f[i] = _depth_and_bin(sg, gax, glx, gly, pz[i], px[i], py[i], nb)


@njit(cache=True, inline="always")
def _depth_and_bin(sg, gax, glx, gly, pz, px, py, nb):
    """(z, bin) of a candidate face of direction sign sg, its plane at pz and its centre's lateral
    coordinates px, py, for the lattice goal (gax along the face's axis, glx, gly across it): z the
    goal's depth in front of the plane, -1.0 where it is not in front or not finite (then traced),
    and the direction's table bin (:func:`_dir_bin`; bin 0's computation where z is -1)."""
    z = sg * (gax - pz)
    rx, ry = glx - px, gly - py
    ok = z > 0.0 and abs(rx) + abs(ry) + z < np.inf
    return (z if ok else -1.0), _dir_bin(rx, ry, z if ok else 1.0, nb)


@njit(cache=True, inline="always")
def occlusion_exceptions(sense, geom, g, cls_idx, work, n_exc, code):
    """Clear the goal bit of every occludable face whose sight line is blocked.

    A module whose inputs then differ from its class's becomes an exception:
    ``work.mod_idx[m]`` holds its own input index, ``work.exc_list`` lists it and
    ``work.exc_count`` counts it in its class.  Returns the new number of exceptions.
    Only the faces whose class reads the goal can be blocked: their list
    (``work.occ_cand``, per direction from ``work.occ_cand_ptr``, with their geometry in
    ``work.occ_cgeo``) is a function of the rank code, kept for the last few codes (a slot each,
    :func:`code_slot` of ``work.cand_lru``; ``code`` -1: built anew).

    Three passes: every candidate's table bin (:func:`candidate_bins`, all directions), then per
    direction the list of those whose bin is marked (branch-free), then those in candidate order: the table's verdict for a marked bin
    (:func:`_marked_verdict`), the traversal where it is undecided, and the exceptions.  The same verdicts, in the
    same order, as :func:`sight_verdict` face by face.
    """
    nocc = sense.occ_mod.shape[0]
    if nocc == 0:
        return n_exc
    nf = sense.nf
    gl = work.gl
    _lattice_goal(geom, g, gl)
    nb = _table_bins(sense)
    s, kept = code_slot(work.cand_lru, code)
    cand, cptr, cgeo = work.occ_cand[s], work.occ_cand_ptr[s], work.occ_cgeo[s]
    kbin, kdep = work.occ_kbin[s], work.occ_kdep[s]
    if not kept:
        n = 0
        for f in range(nf):
            cptr[f] = n
            bit = 1 << (nf + f)
            for o in range(sense.occ_ptr[f], sense.occ_ptr[f + 1]):
                if cls_idx[sense.mod_class[sense.occ_mod[o]]] & bit:
                    cand[n] = o
                    cgeo[0, n], cgeo[1, n], cgeo[2, n] = sense.occ_geo[o, 0], sense.occ_geo[o, 1], sense.occ_geo[o, 2]
                    kbin[0, n] = -1                 # no table entry known
                    n += 1
        cptr[nf] = n
    if nocc <= FEW_OCCLUDABLE:
        return _few_occlusions(sense, geom, work, cand, cptr, cgeo, gl, nb, n_exc, cls_idx)
    # 1. depth z and table bin of each candidate, and the bins' table entries
    candidate_bins(cgeo, cptr, gl, work.occ_z, work.occ_bin, nb, nf)
    if nb > 0:
        table_entries(sense, cand, work.occ_bin, kbin, kdep, cptr[nf])
    for f in range(nf):                     # the occludable faces come grouped by direction
        bit = 1 << (nf + f)
        c0, c1 = cptr[f], cptr[f + 1]
        zs = work.occ_z[c0:c1]
        # 2. those a cell might block (the bin's mark), or that the table cannot judge
        look = work.occ_look
        nl = 0
        if nb == 0:
            for i in range(c1 - c0):
                look[i] = i
            nl = c1 - c0
        else:
            for i in range(c1 - c0):
                look[nl] = i
                nl += (kbin[1, c0 + i] & 1) | (zs[i] < 0.0)
        # 3. in candidate order: surely blocked, else traced; the blocked faces' modules become exceptions
        for j in range(nl):
            i = look[j]
            o = cand[c0 + i]
            z = zs[i]
            vis = UNDECIDED if nb == 0 or not z > 0.0 else \
                _depth_verdict(z, sense.occ_far[o], kbin[1, c0 + i] >> 1 == 1, kdep[c0 + i])
            m = sense.occ_mod[o]
            if vis == UNDECIDED:
                vis = _traced(sense, geom, work, o, m, f, gl)
            n_exc = _blocked_exception(sense, work, cls_idx, m, bit, vis, n_exc)
    return n_exc


@njit(cache=True, inline="always")
def _blocked_exception(sense, work, cls_idx, m, bit, vis, n_exc):
    """A face of module m whose sight line is BLOCKED (``vis``): its goal bit ``bit`` cleared in the
    module's own inputs, the module listed as an exception if it is not one yet; returns the number of
    exceptions."""
    if vis == BLOCKED:
        cl = sense.mod_class[m]
        mi = work.mod_idx[m]
        if mi < 0:
            work.exc_list[n_exc] = m
            n_exc += 1
            work.exc_count[cl] += 1
            mi = cls_idx[cl]
        work.mod_idx[m] = mi & ~bit
    return n_exc


#: robots with at most this many occludable faces decide them in one pass (:func:`_few_occlusions`;
#: measured: faster up to about 25 faces, even at 32, slower from 48 on, docs/performance.md)
FEW_OCCLUDABLE = 32


@njit(cache=True, inline="always")
def _few_occlusions(sense, geom, work, cand, cptr, cgeo, gl, nb, n_exc, cls_idx):
    """:func:`occlusion_exceptions`' passes 1-3 in one loop over the candidates, for a robot of at most
    :data:`FEW_OCCLUDABLE` occludable faces: each candidate's depth and bin as :func:`candidate_bins`
    computes them (:func:`_depth_and_bin`), its table entry read where it is used (no kept entries:
    for a few faces the tables stay in the cache), then the verdict and, where undecided, the
    traversal.  The same verdicts in the same order, so the same exceptions in the same order; what a
    few faces spare is the passes' fixed cost (a call and a loop per direction, about 100 ns a step
    on the 7-module ``plus3d.json``, most of its step beyond a box's)."""
    for f in range(sense.nf):
        bit = 1 << (sense.nf + f)
        ax = f >> 1
        sg = 1.0 if f & 1 else -1.0
        gax, glx, gly = gl[ax], gl[(ax + 1) % 3], gl[(ax + 2) % 3]
        for c in range(cptr[f], cptr[f + 1]):
            z, k = _depth_and_bin(sg, gax, glx, gly, cgeo[0, c], cgeo[1, c], cgeo[2, c], nb)
            o = cand[c]
            if nb == 0 or not z > 0.0:
                vis = UNDECIDED
            else:
                sh = np.uint64(k & 63)
                if (sense.occ_bins[o, k >> 6] >> sh) & np.uint64(1) == 0:
                    continue                # an unmarked bin: clear
                vis = _depth_verdict(z, sense.occ_far[o], (sense.occ_sure[o, k >> 6] >> sh) & np.uint64(1) == 1,
                                     sense.occ_depth[o, k])
            m = sense.occ_mod[o]
            if vis == UNDECIDED:
                vis = _traced(sense, geom, work, o, m, f, gl)
            n_exc = _blocked_exception(sense, work, cls_idx, m, bit, vis, n_exc)
    return n_exc


@njit(cache=True, inline="always")
def driving_classes(sense, ctl, work, code):
    """The classes whose inputs drive a line (into ``work.drv_cls``, listed once per rank code);
    returns their number."""
    drv = work.drv_cls
    if work.memo[5] != code:
        n = 0
        for k in range(sense.cls_code.shape[0]):
            if ctl.line_table[work.cls_idx[k]] != 0:
                drv[n] = k
                n += 1
        work.memo[5], work.memo[6] = code, n
    return work.memo[6]


#: a module that drives a line becomes its hint for the next step (:func:`gated_lines`) when more than
#: this many modules were looked at before it (a hint where the search is short costs more than it saves)
WITNESS_AFTER = 2


@njit(cache=True, _nrt=False)
def gated_lines(sense, geom, ctl, work, g, code):
    """The lines of a line-gated controller (``ctl.lines_gated``) for the body-frame goal g (3,),
    sight lines included, without listing the blocked faces.

    Blocking a sight line can only remove a line, so the lines lie between those driven by
    modules no sight line can block (the classes' free modules) and those some class drives
    with every sight line clear (both a function of the rank code, memo[9..11]).  Each line
    in between is settled module by module (their readings with their own blocked faces) until
    a module drives it, or no module does: first the module that drove it last time, if finding it
    took more than ``WITNESS_AFTER`` modules (``work.line_wit``, a hint: the lines are an OR, so
    whichever module settles a line, the lines are the same), then the classes in order.  The same lines as the full evaluation."""
    cls_idx = work.cls_idx
    n = driving_classes(sense, ctl, work, code)
    drv = work.drv_cls
    if work.memo[9] != code:
        upper = sure = 0
        for i in range(n):
            k = drv[i]
            if sense.cls_count[k] > 0:
                lt = ctl.line_table[cls_idx[k]]
                upper |= lt
                if sense.cls_free[k] > 0:
                    sure |= lt
        work.memo[9], work.memo[10], work.memo[11] = code, upper, sure
    lines = work.memo[11]
    todo = work.memo[10] & ~lines
    if todo == 0:
        return lines
    gl = work.gl
    _lattice_goal(geom, g, gl)
    nb = _table_bins(sense)
    wit = work.line_wit
    b = 0                                   # the next line whose hint to try
    i = j = jend = sk = 0                   # the scan: class drv[i - 1] (input index sk), its modules j .. jend
    looked = 0
    while todo:                             # one evaluation site (inlined once): hints first, then the scan
        m, hint = -1, -1
        while b < ctl.n_lines and m < 0:
            h = wit[b]
            if h >= 0 and (todo >> b) & 1:
                ck = cls_idx[sense.mod_class[h]]
                if (ctl.line_table[ck] >> b) & 1:
                    m, hint = h, b
                else:
                    wit[b] = -1
            b += 1
        if m < 0:
            while j >= jend:
                if i >= n:
                    return lines
                k = drv[i]
                i += 1
                if ctl.line_table[cls_idx[k]] & todo:
                    sk, j, jend = cls_idx[k], sense.cls_occ_ptr[k], sense.cls_occ_ptr[k + 1]
            m, ck = sense.cls_occ_mod[j], sk
            j += 1
            looked += 1
        got = ctl.line_table[_sighted_idx(sense, geom, work, m, ck, gl, nb)]
        new = got & todo
        if hint >= 0:
            if not (got >> hint) & 1:
                wit[hint] = -1              # it no longer drives the line: no hint until one does
        elif new:
            for t in range(ctl.n_lines):
                if (new >> t) & 1:          # a hint only where the search was long
                    wit[t] = m if looked > WITNESS_AFTER else -1
        lines |= got
        todo &= ~lines
    return lines


@njit(cache=True, inline="always")
def _sighted_idx(sense, geom, work, m, idx, gl, nb):
    """Module m's input index: its class's ``idx`` with the goal bits of its blocked faces cleared."""
    nf = sense.nf
    for t in range(sense.mod_occ_ptr[m], sense.mod_occ_ptr[m + 1]):
        o = sense.mod_occ[t]
        bit = 1 << (nf + sense.occ_face[o])
        if idx & bit and sight_verdict(sense, geom, work, o, gl, nb) == BLOCKED:
            idx &= ~bit
    return idx


@njit(cache=True, inline="always")
def _module_idx(ctl, sense, work, code, m, from_table):
    """Input index (c | d << nf) of module m this step: its own if it is an exception,
    else its class's (from the table row ``code`` or from ``work.cls_idx``)."""
    mi = work.mod_idx[m]
    if mi >= 0:
        return mi
    k = sense.mod_class[m]
    return ctl.tab_cls_idx[code, k] if from_table else work.cls_idx[k]


@njit(cache=True, inline="always")
def _class_masks(ctl, work, code, high, from_table, pm):
    """pm[k] = class k's pump mask this step (the masks :func:`_face_pump` reads)."""
    for k in range(pm.shape[0]):
        idx = ctl.tab_cls_idx[code, k] if from_table else work.cls_idx[k]
        pm[k] = ctl.pump_table[idx | high]


@njit(cache=True, inline="always")
def _face_pump(ctl, sense, work, f, high, pm):
    """Face f's pump as its module's inputs command it this step (0 or 1), before actuation noise;
    ``high``: the lines shifted above the inputs; pm: the step's class masks (:func:`_class_masks`),
    read for a module that reads as its class."""
    m = ctl.face_mod[f]
    mi = work.mod_idx[m]
    p = ctl.pump_table[mi | high] if mi >= 0 else pm[sense.mod_class[m]]
    return (p >> ctl.face_bit[f]) & 1


@njit(cache=True, inline="always")
def _exception(work, m, k, cls_idx, n_exc):
    """Module m (of class k) reads differently from its class this step: listed as an exception if it
    is not one yet.  Returns (its input index so far, the new number of exceptions)."""
    mi = work.mod_idx[m]
    if mi >= 0:
        return mi, n_exc
    work.exc_list[n_exc] = m
    work.exc_count[k] += 1
    return cls_idx[k], n_exc + 1


@njit(cache=True, inline="always")
def alias_masks(words, bits, x, tmp, n):
    """Walker alias draws from the table ``words`` (:func:`mhpsim.engine.plan.alias_words`, ``bits``
    bits an outcome): x[j] for j < n, a 64-bit random word, becomes its outcome in place: its top
    ``bits`` bits c if its low 64 - bits bits are below the threshold ``words[c] >> bits``, else the
    alias ``words[c]`` & (2^bits - 1).  tmp (n,) scratch; unsigned indices (no wraparound test).  Two
    loops: each word's table entry into tmp (the loads alone), then the comparison and the choice.
    One loop that loads and chooses was not vectorized (LLVM's cost of a gather) and ran at about
    2.8 cycles an element; split, the loads run at about one a cycle and the choice vectorizes
    (docs/performance.md "Sensor masks in two passes").  The same loads and comparisons: the same
    masks."""
    b = np.uint64(bits)
    sh = np.uint64(64) - b
    low = (np.uint64(1) << sh) - np.uint64(1)
    am = (np.uint64(1) << b) - np.uint64(1)
    for j in range(np.uint64(n)):
        tmp[j] = np.int64(words[np.uint64(x[j]) >> sh])
    for j in range(np.uint64(n)):
        v, w = np.uint64(x[j]), np.uint64(tmp[j])
        x[j] = np.int64(v >> sh if (v & low) < (w >> b) else w & am)


@njit(cache=True, inline="always")
def sensor_masks(noise, key_s, n, masks, tmp):
    """masks[j] (j < n) = the sensor mask of module j this step: the 64 bits of element j of the
    step's stream through the alias table of every mask (0: the module is not changed; its law in
    ``noise.alias_word``, :func:`mhpsim.engine.plan.alias_words`); tmp (n,) scratch.  One mix and one
    table load an element, no branch; unsigned indices (no wraparound test, which kept the loop from
    vectorizing).  The mixes alone in one loop (the stream's counter carried from element to element:
    no multiplication by the index; this loop vectorizes), then the table (:func:`alias_masks`; its
    loads kept the mixes from vectorizing when they shared a loop)."""
    z = key_s
    for j in range(np.uint64(n)):
        masks[j] = np.int64(mix(z))
        z += _GOLDEN
    alias_masks(noise.alias_word, noise.alias_bits, masks, tmp, n)


@njit(cache=True, inline="always")
def actuation_draw(b, pa_bits, pa_half_bits):
    """The actuation-noise draw of one pump from the top 53 bits b of its stream element: 0 (as
    commanded: ``u >= pa``), 1 (replaced, drawn off) or 2 (replaced, drawn on: ``u >= pa / 2``), with
    the thresholds of :func:`mhpsim.engine.plan.uniform_threshold` (exactly the comparisons of u)."""
    return np.int64(b < pa_bits) * (1 + np.int64(b >= pa_half_bits))


@njit(cache=True, inline="always")
def burst_update(end, val, b, pa_bits, pa_half_bits, until):
    """A pump's burst state (end step, held state) after this step's draw b (as
    :func:`actuation_draw`): a hit (re)starts the burst until ``until`` holding the drawn state.
    Branch-free, on int32 (vector loops: docs/performance.md "Calls")."""
    hit = np.int32(b < pa_bits)
    end += hit * (until - end)
    val += hit * (np.int32(b >= pa_half_bits) - val)
    return end, val


@njit(cache=True, inline="always")
def burst_pass(noise, work, key_a, n, act):
    """Every pump's burst this step (the burst model, docs/model.md "Noise models"), without a branch:
    a hit, u < pa for the element f of the actuation stream (u = :func:`uniform`; here its 53 bits
    against ``noise.pa_bits``, the same verdict), (re)starts pump f's burst for ``noise.hold`` steps,
    holding the state u >= pa / 2 (``noise.pa_half_bits``); act[f] = 0 (no burst) or 1 + the state it
    holds, for the n actuated faces (int32 state: vector loops, docs/performance.md "Calls")."""
    kk = work.burst_k[0]
    k32, until = np.int32(kk), np.int32(kk + noise.hold)
    for f in range(n):
        u = np.uint64(f)
        b = mix(key_a + u * _GOLDEN) >> _U11
        end, val = burst_update(work.pump_end[u], work.pump_val[u], b, noise.pa_bits, noise.pa_half_bits, until)
        work.pump_end[u], work.pump_val[u] = end, val
        act[u] = np.int64(end > k32) * (1 + val)


@njit(cache=True, inline="always")
def actuation_draws(noise, key_a, n, act):
    """The actuation-noise draws of the n actuated faces this step into act[:n]: 0 (face f's pump as
    commanded), 1 (replaced, drawn off) or 2 (replaced, drawn on), from the top 53 bits of element f
    of the actuation stream: ``uniform(key_a, f) < pa`` replaces the pump, and it is drawn on iff
    ``uniform(key_a, f) >= pa / 2`` (the verdicts of :func:`pump_hit`; flip reads only whether
    act[f] is nonzero).  One loop without a branch over contiguous faces: it vectorizes, and the
    element's counter key_a + f golden is carried from face to face (an addition, no multiplication:
    the multiplications of the mix are what this loop costs)."""
    draws_into(noise.pa_bits, noise.pa_half_bits, key_a, n, act)


@njit(cache=True, inline="always")
def draws_into(pa_bits, pa_half_bits, key_a, n, act):
    """:func:`actuation_draws` for the thresholds pa_bits, pa_half_bits."""
    z = key_a
    for f in range(np.uint64(n)):
        b = mix(z) >> _U11
        act[f] = actuation_draw(b, pa_bits, pa_half_bits)
        z += _GOLDEN


@njit(cache=True, inline="always")
def pump_draws(noise, work, key_a, n, act):
    """:func:`actuation_draws` into act (``work.act_draw``), except under the held model while act holds
    the draws of key_a already: its key is the trial's (:func:`_noise_key`), so every step of a trial
    draws the same values, which are made once (``work.held_key[2:]``).  A new key also empties the
    trial's cache of replaced-pump sums (:func:`held_pump_sums`)."""
    if noise.model != HELD:
        actuation_draws(noise, key_a, n, act)
    elif held_draws_into(noise.pa_bits, noise.pa_half_bits, work.held_key, key_a, n, act):
        hs = work.held_sums
        for j in range(hs.shape[0]):
            hs[j, 0] = 0


@njit(cache=True, inline="always")
def held_draws_into(pa_bits, pa_half_bits, held_key, key_a, n, act):
    """:func:`draws_into` unless act holds the draws of key_a already (``held_key[2]``, ``held_key[3]`` = 1:
    the held model's, whose key is the trial's); True if it drew them now."""
    if held_key[3] == 1 and held_key[2] == key_a:
        return False
    draws_into(pa_bits, pa_half_bits, key_a, n, act)
    held_key[2], held_key[3] = key_a, 1
    return True


@njit(cache=True, inline="always")
def held_pump_sums(noise, work, W, grp, act, F, on):
    """:func:`grouped_sums` of the draws act (:func:`pump_draws`) for the group word ``on``; under the held
    model the draws are the trial's, so the sums are a function of ``on`` alone, kept per trial in
    ``work.held_sums`` (a slot per word, by its low bits: the same integers as computing them again)."""
    if noise.model != HELD:
        return grouped_sums(W, grp, noise.model, act, F, on)
    hs = work.held_sums
    word = np.int64(on)                         # at most 63 groups: the top bit is clear
    slot = (word ^ (word >> 11) ^ (word >> 29)) & (hs.shape[0] - 1)
    row = hs[slot]
    if row[0] == 1 and row[1] == word:
        return row[2], row[3], row[4], row[5], row[6], row[7], row[8]
    dc, s0, s1, s2, s3, s4, s5 = grouped_sums(W, grp, noise.model, act, F, on)
    row[0], row[1], row[2] = 1, word, dc
    row[3], row[4], row[5], row[6], row[7], row[8] = s0, s1, s2, s3, s4, s5
    return dc, s0, s1, s2, s3, s4, s5


@njit(cache=True, inline="always")
def replaced_pump(noise, a, cur):
    """Pump state after the actuation draw a (:func:`actuation_draws`) of a pump commanded cur: flip
    negates a replaced pump, replace and held take its drawn state (a - 1)."""
    return replaced_state(noise.model, a, cur)


@njit(cache=True, inline="always")
def replaced_state(model, a, cur):
    """:func:`replaced_pump` for the noise model ``model``."""
    if model == FLIP:
        return cur ^ np.int64(a != 0)
    return cur + np.int64(a > 0) * (a - 1 - cur)


@njit(cache=True, inline="always")
def nonzero_list(a, n, out):
    """The indices j < n with a[j] != 0, in increasing order, into out[:count]; returns count
    (without a branch: the verdicts are unpredictable at the noise levels studied)."""
    count = 0
    for j in range(n):
        out[count] = j
        count += a[np.uint64(j)] != 0
    return count


@njit(cache=True, inline="always")
def _held_values(key_s, n, j, e):
    """The random values of the faulty sensors e of module j (held, burst): element n + 1 + j."""
    return int(mix(key_s + np.uint64(n + 1 + j) * _GOLDEN) >> _U11) & e


@njit(cache=True, inline="always")
def held_sensor_masks(noise, work, key_s):
    """The held model's sensor draws of the trial whose key is key_s, for every module of
    ``noise.surf_mod`` (S,): ``work.held_masks[j]`` = its faulty sensors' mask (:func:`sensor_masks`)
    | their values (:func:`_held_values`) << 32 (masks have at most 12 bits; 0: no faulty sensor).
    Every held draw is the trial's (key_s is its step-0 key), so they are made at its first step and
    kept while the key stays the same (``work.held_key[0]``, ``[1]`` = 1 once drawn): the same values
    as drawing them again."""
    S = noise.surf_mod.shape[0]
    masks = work.held_masks
    if work.held_key[0] != key_s or work.held_key[1] == 0:
        sensor_masks(noise, key_s, S, masks, work.dense_idx)
        for j in range(S):
            u = np.uint64(j)            # unsigned: no wraparound test, so the loop vectorizes
            masks[u] |= _held_values(key_s, S, j, masks[u]) << 32
        work.held_key[0], work.held_key[1] = key_s, 1
    return masks


@njit(cache=True, inline="always")
def surface_sensor_noise(noise, sense, work, key_s, cls_idx, n_exc):
    """Sensor noise (replace, flip, held) of the modules ``noise.surf_mod`` (S,) for one step: each
    module's mask (:func:`sensor_masks`); replace and flip XOR it into the readings, held sets the
    masked (faulty) sensors to the trial's own random values.  The changed modules (a nonzero mask,
    listed without a branch) become exceptions (``work.mod_idx``); returns the number of exceptions."""
    S = noise.surf_mod.shape[0]
    held = noise.model == HELD
    masks, hits = work.dense_pm, work.hit_list
    if held:                            # the trial's draws, made at its first step
        masks = held_sensor_masks(noise, work, key_s)
    else:
        sensor_masks(noise, key_s, S, masks, work.dense_idx)
    for i in range(nonzero_list(masks, S, hits)):
        j = hits[i]
        m = noise.surf_mod[j]
        e = masks[j]
        cur, n_exc = _exception(work, m, sense.mod_class[m], cls_idx, n_exc)
        if held:                          # faulty sensors read their own random values
            f = e & 0xFFFFFFFF
            work.mod_idx[m] = (cur & ~(f << noise.shift)) | ((e >> 32) << noise.shift)
        else:
            work.mod_idx[m] = cur ^ (e << noise.shift)
    return n_exc


@njit(cache=True, inline="always")
def dense_sensor_noise(noise, sense, ctl, work, key_s, cls_idx):
    """Sensor noise as :func:`surface_sensor_noise` (the same draws: the same readings), for every
    module of ``noise.surf_mod`` (S,) and without a branch on the draws: the masks (0: not hit)
    into ``work.dense_pm``, then each module's inputs into ``work.dense_idx`` (a blocked face as
    ``work.mod_idx`` has it), class by class.  Returns the OR of their lines (not looked up any more once every line
    is on: the same OR).  Used where most
    modules are hit (``noise.dense``): a branch on a coin flip costs more than the draws of the
    modules that are not hit."""
    S = noise.surf_mod.shape[0]
    shift = noise.shift
    masks, out = work.dense_pm, work.dense_idx
    if noise.model == BURST:
        # each module's hit sensors (re)start a burst holding a random value for noise.hold steps;
        # a sensor in a burst reads its value (the state of :func:`_burst_sensors`, kept per place
        # j in surf_mod, which holds every module, interior ones too);
        # then masks[j] = active bits | their values << 32
        sensor_masks(noise, key_s, S, masks, work.dense_idx)
        kk = work.burst_k[0]
        act = work.dense_idx                # scratch here: pass A below overwrites it
        for j in range(S):
            u = np.uint64(j)
            e = masks[u]
            work.burst_val[u] = (work.burst_val[u] & ~e) | _held_values(key_s, S, j, e)
            act[u] = 0
        # one row per sensor bit: loops over j, on int32 step numbers; keep this form: the int64
        # update, and an int32 one with every operation cast back to int32, compile to masked
        # stores (vpmaskmov), slow on AMD processors (docs/performance.md "Calls")
        k32, until = np.int32(kk), np.int32(kk + noise.hold)
        for t in range(work.burst_end.shape[0]):
            row = work.burst_end[t]
            for j in range(S):
                u = np.uint64(j)
                end = row[u]
                end += np.int32((masks[u] >> t) & 1) * (until - end)
                row[u] = end
                act[u] |= np.int64(end > k32) << t
        for j in range(S):
            u = np.uint64(j)
            masks[u] = act[u] | ((work.burst_val[u] & act[u]) << 32)
    elif noise.model == HELD:
        masks = held_sensor_masks(noise, work, key_s)
    else:
        sensor_masks(noise, key_s, S, masks, work.dense_idx)
    occluded = sense.occ_mod.shape[0] > 0
    all_lines = (1 << ctl.n_lines) - 1
    look = all_lines != 0               # the OR of the lines: nothing to add once every line is on
    lines = 0
    for k in range(noise.dense_ptr.shape[0] - 1):
        ck = cls_idx[k]
        for j in range(noise.dense_ptr[k], noise.dense_ptr[k + 1]):
            u = np.uint64(j)
            cur = ck
            if occluded:
                mi = work.mod_idx[noise.surf_mod[u]]
                cur = ck + np.int64(mi >= 0) * (mi - ck)
            e = masks[u]
            if noise.model == HELD or noise.model == BURST:     # the masked sensors read their values
                f = e & 0xFFFFFFFF
                idx = (cur & ~(f << shift)) | ((e >> 32) << shift)
            else:
                idx = cur ^ (e << shift)
            out[u] = idx
            if look:
                lines |= ctl.line_table[np.uint64(idx)]
        look = look and lines != all_lines
    return lines


@njit(cache=True, inline="always")
def _dense_exceptions(noise, sense, work, cls_idx, n_exc):
    """After :func:`dense_sensor_noise`: every module whose inputs differ from its class's listed as
    an exception (``work.mod_idx``), as the exception path would have it (for a recorded step)."""
    for j in range(noise.surf_mod.shape[0]):
        m = noise.surf_mod[j]
        k = sense.mod_class[m]
        idx = work.dense_idx[j]
        if work.mod_idx[m] >= 0:
            work.mod_idx[m] = idx
        elif idx != cls_idx[k]:
            work.exc_list[n_exc] = m
            n_exc += 1
            work.exc_count[k] += 1
            work.mod_idx[m] = idx
    return n_exc


@njit(cache=True, inline="always")
def census_face(census, ctl, f, c):
    """Pump census (``work.census`` (nf, 4)): face f's pump counted c (+1, 0 or -1) times."""
    i = ctl.face_bit[f]
    census[i, 0] += c
    census[i, 1] += c * ctl.face_cell[f, 0]
    census[i, 2] += c * ctl.face_cell[f, 1]
    census[i, 3] += c * ctl.face_cell[f, 2]


@njit(cache=True, inline="always")
def census_classes(ctl, cls_idx, high, census):
    """The census of every class's pumps (each module as its class) into census (nf, 4)."""
    nf = ctl.nf
    for i in range(nf):
        for j in range(4):
            census[i, j] = 0
    for k in range(cls_idx.shape[0]):
        m = ctl.pump_table[cls_idx[k] | high]
        for i in range(nf):
            if (m >> i) & 1 and ctl.cls_nface[k, i] > 0:
                census[i, 0] += ctl.cls_nface[k, i]
                for j in range(3):
                    census[i, 1 + j] += ctl.cls_csum[k, i, j]


@njit(cache=True, inline="always")
def census_dense(noise, ctl, work, high, key_a, census):
    """The census of every surface module's pumps from its inputs ``work.dense_idx``: each module's
    pump mask, then the actuated faces direction by direction (``Noise.dir_*``: one loop each, the
    sums in registers; integers, so the order is free); with actuation
    noise (not burst) each face's pump is replaced there too (the draw of :func:`pump_hit`, on the
    53 bits of element f of the actuation stream: the same pumps as the exception path's)."""
    nf = ctl.nf
    pm = work.dense_pm
    for j in range(noise.surf_mod.shape[0]):
        u = np.uint64(j)
        pm[u] = ctl.pump_table[np.uint64(work.dense_idx[u] | high)]
    cx, cy, cz = noise.dir_cell[0], noise.dir_cell[1], noise.dir_cell[2]     # rows: vectorized
    act = work.hit_list
    if noise.pa > 0.0 and noise.model == BURST:
        burst_pass(noise, work, key_a, ctl.face_mod.shape[0], act)
    pos, fr = noise.dir_pos, noise.dir_face
    for i in range(nf):                 # direction by direction: one long loop each, which vectorizes
        lo, hi = noise.dir_ptr[i], noise.dir_ptr[i + 1]
        n = x = y = z = 0
        if noise.pa > 0.0 and noise.model == BURST:
            for t in range(lo, hi):
                u = np.uint64(t)
                c = (pm[np.uint64(pos[u])] >> i) & 1
                a = act[np.uint64(fr[u])]           # 0: as commanded, 1: off, 2: on (a burst)
                c += np.int64(a > 0) * (a - 1 - c)
                on = -c
                n += c
                x += cx[u] & on
                y += cy[u] & on
                z += cz[u] & on
        elif noise.pa > 0.0:
            flip = noise.model == FLIP
            for t in range(lo, hi):
                u = np.uint64(t)
                c = (pm[np.uint64(pos[u])] >> i) & 1
                b = mix(key_a + noise.dir_step[u]) >> _U11        # element fr[u] of the stream
                hit = np.int64(b < noise.pa_bits)
                new = 1 - c if flip else np.int64(b >= noise.pa_half_bits)
                c += hit * (new - c)
                on = -c
                n += c
                x += cx[u] & on
                y += cy[u] & on
                z += cz[u] & on
        else:
            for t in range(lo, hi):
                u = np.uint64(t)            # unsigned: no wraparound test, so the loop vectorizes
                c = (pm[np.uint64(pos[u])] >> i) & 1
                on = -c                     # all ones or zero: a mask, no multiplication
                n += c
                x += cx[u] & on
                y += cy[u] & on
                z += cz[u] & on
        census[i, 0] = n
        census[i, 1] = x
        census[i, 2] = y
        census[i, 3] = z


@njit(cache=True, inline="always")
def census_wrench(ctl, census, thrust):
    """The pump wrench of a census into thrust (6,): per direction i, n_i (F_i, a_i x F_i) plus
    s C_i x F_i (:func:`mhpsim.engine.plan.pump_census`); returns the number of active pumps."""
    s = ctl.cell_size
    t0 = t1 = t2 = t3 = t4 = t5 = 0.0
    count = 0
    for i in range(ctl.nf):
        n = census[i, 0]
        count += n
        fn = float(n)
        f0, f1, f2 = ctl.dir_force[i, 0], ctl.dir_force[i, 1], ctl.dir_force[i, 2]
        c0, c1, c2 = s * float(census[i, 1]), s * float(census[i, 2]), s * float(census[i, 3])
        t0 += fn * f0
        t1 += fn * f1
        t2 += fn * f2
        t3 += fn * ctl.dir_torque[i, 0] + (c1 * f2 - c2 * f1)
        t4 += fn * ctl.dir_torque[i, 1] + (c2 * f0 - c0 * f2)
        t5 += fn * ctl.dir_torque[i, 2] + (c0 * f1 - c1 * f0)
    thrust[0], thrust[1], thrust[2], thrust[3], thrust[4], thrust[5] = t0, t1, t2, t3, t4, t5
    return count


@njit(cache=True, inline="always")
def pump_hit(noise, u, cur):
    """A pump's state after an actuation-noise hit (u < pa), from its uniform u: the draw
    1 + (u >= pa / 2) through :func:`replaced_pump` (flip negates the command, replace and
    held take the drawn state)."""
    return replaced_pump(noise, 1 + np.int64(u >= 0.5 * noise.pa), cur)


@njit(cache=True, inline="always")
def line_copies(mem_src, lines):
    """The next state word of a controller whose state bits copy lines: bit j = line mem_src[j]."""
    w = 0
    for j in range(mem_src.shape[0]):
        w |= ((lines >> mem_src[j]) & 1) << j
    return w


@njit(cache=True, _nrt=False, inline="always")
def _boolean_control(sense, geom, ctl, noise, g, key_s, key_a, work, thrust, recording, rec_pumps, rec_d):
    """Pump wrench (into ``thrust``) of a Boolean controller for one trial-step.

    Returns (number of active external pumps, line bit mask).  Every module's inputs
    are its contact class's (plane ranks of the goal), except for modules with a
    blocked sight line or corrupted sensors (the exceptions).  Lines: wired OR over
    the classes with a module that is no exception, the exceptions and (with sensor
    noise) one draw for all interior modules from the exact law of their OR.  Pumps:
    the class sums plus a correction per exception and per replaced pump.  With
    ``recording``, each actuated face's pump state and goal reading go to
    ``rec_pumps``/``rec_d`` (F,).  A box without sensor noise (no exception possible)
    reads lines and class sums straight from the table.  A controller whose state bits copy its
    lines (``ctl.mem_src``) reads the last step's lines as its state (``work.mem[0]``) and keeps
    this step's for the next.
    """
    nf = sense.nf
    code = plane_ranks(sense, g, work.ranks)
    K = sense.cls_code.shape[0]
    from_table = ctl.has_table and sense.occ_mod.shape[0] == 0 and noise.ps == 0.0
    # sensor noise, most modules hit: every surface module in turn
    dense = noise.dense
    n_exc = 0
    if from_table:
        lines = ctl.tab_lines[code]
    else:
        cls_idx = work.cls_idx
        if work.memo[0] != code:            # the class inputs are a function of the rank code
            if ctl.has_table:
                for k in range(K):
                    cls_idx[k] = ctl.tab_cls_idx[code, k]
            else:
                kept_class_inputs(sense, work, code)
            work.memo[0] = code
        # noise-free, pumps that read no goal bit, monotone lines: sight lines only as far as
        # the lines need them (a recording, which writes every face's reading, lists them all)
        gated = ctl.lines_gated and noise.ps == 0.0 and not recording
        if gated:
            n_exc = 0
        else:
            n_exc = occlusion_exceptions(sense, geom, g, cls_idx, work, 0, code)
        lines = 0
        int_noisy = False
        if gated:
            lines = gated_lines(sense, geom, ctl, work, g, code)
        elif noise.ps > 0.0 and noise.model == BURST and not dense:
            n_exc = _burst_sensors(noise, sense, work, key_s, cls_idx, n_exc)
        elif noise.ps > 0.0:
            if noise.int_class >= 0:
                lines = draw(noise.int_cdf, uniform(key_s, noise.surf_mod.shape[0]))
                int_noisy = True
            if dense:
                lines |= dense_sensor_noise(noise, sense, ctl, work, key_s, cls_idx)
                if recording:               # the recording reads each module's inputs as an exception
                    n_exc = _dense_exceptions(noise, sense, work, cls_idx, n_exc)
            else:
                n_exc = surface_sensor_noise(noise, sense, work, key_s, cls_idx, n_exc)
        if dense or gated:
            pass                            # every surface module's lines are in already
        elif n_exc == 0 and not int_noisy and ctl.has_table:
            lines = ctl.tab_lines[code]
        elif ctl.n_lines == 0:
            lines = 0                       # no line to drive (3D-0SP): the exceptions need no look
        else:
            # only classes whose inputs drive a line can add to the OR: listed once per rank code
            drv = work.drv_cls
            for i in range(driving_classes(sense, ctl, work, code)):
                k = drv[i]
                live = sense.cls_count[k] - work.exc_count[k]
                if int_noisy and k == noise.int_class:
                    live = 0
                if live > 0:
                    lines |= ctl.line_table[cls_idx[k]]
            for i in range(n_exc):
                lines |= ctl.line_table[work.mod_idx[work.exc_list[i]]]
    # the pumps read the lines and (a controller whose state copies its lines) the last step's lines
    plines = lines | (work.mem[0] << ctl.n_lines) if ctl.mem_src.shape[0] > 0 else lines
    high = plines << (2 * nf)
    if noise.ps > 0.0:
        count = _census_pumps(sense, ctl, noise, work, code, plines, key_a, dense, n_exc, thrust)
    else:
        count = _float_pumps(sense, ctl, noise, work, code, plines, key_a, from_table, n_exc, thrust)
    if ctl.mem_src.shape[0] > 0:
        work.mem[0] = line_copies(ctl.mem_src, lines)
    if recording:
        pa = noise.pa
        for f in range(ctl.face_mod.shape[0]):
            idx = _module_idx(ctl, sense, work, code, ctl.face_mod[f], from_table)
            bit = ctl.face_bit[f]
            on = (ctl.pump_table[idx | high] >> bit) & 1
            if pa > 0.0 and noise.model == BURST:
                if work.pump_end[f] > work.burst_k[0]:
                    on = work.pump_val[f]
            elif pa > 0.0:
                u = uniform(key_a, f)
                if u < pa:
                    on = pump_hit(noise, u, on)
            rec_pumps[f] = on == 1
            rec_d[f] = (idx >> (nf + bit)) & 1 == 1
    for i in range(n_exc):
        m = work.exc_list[i]
        work.mod_idx[m] = -1
        work.exc_count[sense.mod_class[m]] = 0
    return count, lines


@njit(cache=True, inline="always")
def held_control(sense, geom, ctl, noise, g, key_s, key_a, work, thrust, recording):
    """:func:`_boolean_control` under the held noise model on a robot without sight lines to trace (a box),
    not recording.  Every draw of the held model is the trial's (:func:`_noise_key`), so each module's
    inputs are a function of the rank code of the goal alone, and the step's lines, pump count and
    wrench of (rank code, state word): kept in ``work.held_ctl``/``work.held_thrust`` (a slot per
    pair, by their low bits) while the keys of the draws (key_s, key_a: ``work.held_key[4:6]``) stay
    the same; they give the same numbers as computing them again.  ``recording``: False, the caller's
    run-time bool (a literal False would be a type of its own, and compile ``boolean_control`` twice)."""
    hk, hc, ht = work.held_key, work.held_ctl, work.held_thrust
    if hk[6] != 1 or hk[4] != key_s or hk[5] != key_a:     # other draws (a new trial): an empty cache
        for j in range(hc.shape[0]):
            hc[j, 0] = 0
        hk[4], hk[5], hk[6] = key_s, key_a, 1
    code = plane_ranks(sense, g, work.ranks)
    mem = work.mem[0]
    slot = (code ^ (code >> 6) ^ (code >> 12) ^ (mem * 40503)) & (hc.shape[0] - 1)
    row = hc[slot]
    if row[0] == 1 and row[1] == code and row[2] == mem:
        for j in range(6):
            thrust[j] = ht[slot, j]
        lines = row[3]
        if ctl.mem_src.shape[0] > 0:
            work.mem[0] = line_copies(ctl.mem_src, lines)
        return row[4], lines
    # a miss (a rank code and state not seen this trial) calls the control compiled once, not a second
    # inlined copy of it in run_boolean (about half of the kernel's compile time); the probes call it too
    count, lines = boolean_control(sense, geom, ctl, noise, g, key_s, key_a, work, thrust, recording,
                                   work.rec_pumps, work.rec_d)
    row[0], row[1], row[2], row[3], row[4] = 1, code, mem, lines, count
    for j in range(6):
        ht[slot, j] = thrust[j]
    return count, lines


@njit(cache=True, inline="always")
def _same_exceptions(work, n_exc, code, lines):
    """(same, slot): whether this step's exceptions (modules in list order and their input indices)
    and lines are those of the last call with this rank code (kept for the last few codes, slot
    ``slot`` by :func:`code_slot` of ``work.exc_lru``: ``work.exc_prev[slot]``, ``work.exc_key[slot]``):
    then their pump corrections are the same sums of the same terms (``work.exc_sum[slot]``).  Stores
    this step's in the slot for the next call with this code."""
    slot, _ = code_slot(work.exc_lru, code)
    prev, key = work.exc_prev[slot], work.exc_key[slot]
    same = key[0] == code and key[1] == lines and key[2] == n_exc
    for i in range(n_exc):
        m = work.exc_list[i]
        mi = work.mod_idx[m]
        if same and (prev[2 * i] != m or prev[2 * i + 1] != mi):
            same = False
        prev[2 * i], prev[2 * i + 1] = m, mi
    key[0], key[1], key[2] = code, lines, n_exc
    return same, slot


@njit(cache=True, inline="always")
def _exception_pumps(ctl, sense, work, i, high):
    """Exception i this step: (its module m, its pump mask, its class's pump mask) under the lines
    ``high`` (lines << 2 nf); :func:`_float_pumps` and :func:`_census_pumps` correct the class sums
    by the difference, face by face (:func:`_face_delta`)."""
    m = work.exc_list[i]
    return m, ctl.pump_table[work.mod_idx[m] | high], ctl.pump_table[work.cls_idx[sense.mod_class[m]] | high]


@njit(cache=True, inline="always")
def _face_delta(ctl, f, nm, tm):
    """+1, 0 or -1: face f's pump in the mask nm against the mask tm."""
    bit = ctl.face_bit[f]
    return ((nm >> bit) & 1) - ((tm >> bit) & 1)


@njit(cache=True, inline="always")
def _group_word(ctl, pm):
    """The commanded pump of each (class, direction) group (``ctl.face_grp``) as bit g of one word,
    from the class masks pm (:func:`_class_masks`)."""
    on = 0
    for g in range(ctl.grp_cls.shape[0]):
        on |= ((pm[ctl.grp_cls[g]] >> ctl.grp_bit[g]) & 1) << g
    return on


@njit(cache=True, _nrt=False, internal=True)
def grouped_sums(W, grp, model, act, F, on):
    """The pumps actuation noise replaces this step, summed in integers, when every module reads as
    its class: (change of the pump count, s0..s5) with s_j = sum over the faces f of c_f W[j, f],
    c_f = (the pump after the draw act[f], :func:`replaced_state`; the burst model's act reads as
    replace's) - (face f's commanded pump) in {-1, 0, 1}.  For ``exact_sums`` tables
    (plan.exact_face_units) s_j face_unit[j] is then the float sum of the same terms in any order.
    The faces come in at most 63 (class, direction) groups (grp: ``face_grp``), whose commanded pumps
    are one word ``on`` (:func:`_group_word`), so the loop has no table lookup and no branch (it
    vectorizes).  W: ``face_int``, grp: ``face_grp``; a function of its own, given only the arrays
    it reads, so that the trial kernels stay as they were around it (with it inlined, their sensor-noise
    steps ran 3-6% slower)."""
    dc = s0 = s1 = s2 = s3 = s4 = s5 = 0
    for f in range(np.uint64(F)):
        cur = np.int64((on >> np.uint64(grp[f])) & np.uint64(1))
        c = replaced_state(model, act[f], cur) - cur
        dc += c
        s0, s1, s2, s3, s4, s5 = _add_face_int(s0, s1, s2, s3, s4, s5, W, f, np.int32(c))
    return dc, s0, s1, s2, s3, s4, s5


@njit(cache=True, inline="always")
def _sum_slot(code, lines, slots):
    """The slot of the class pump sums' cache (``work.pump_key``, ``slots`` a power of two) for
    (rank code, lines): the top bits of a multiplicative hash of both.  The rank code of a robot
    heading for its goal flickers between a few values as the goal's lateral coordinates cross the
    robot's face planes (on the shapes study's random-1000-s10 with 3D-0SP, 28% of the steps change
    the code, among 4 codes at a time), and a slot by the lines alone held only the last code's sums."""
    h = (np.uint64(code) * np.uint64(0x9E3779B97F4A7C15)) ^ (np.uint64(lines) * np.uint64(0xC2B2AE3D27D4EB4F))
    return np.int64((h >> np.uint64(40)) & np.uint64(slots - 1))


@njit(cache=True, inline="always")
def _float_pumps(sense, ctl, noise, work, code, lines, key_a, from_table, n_exc, thrust):
    """Pump wrench (into thrust) and count without sensor noise: the class sums (the table or
    ``work.memo_sum``, cached by (rank code, lines): a function of them alone), a correction per exception (a blocked face) and per replaced pump, face by
    face in floating point (the oracle's order of the same terms), or the replaced pumps summed in
    integers (:func:`grouped_sums`) where every such sum is exact (``ctl.exact_sums``)."""
    high = lines << (2 * ctl.nf)
    if ctl.has_table:
        for j in range(6):
            thrust[j] = ctl.tab_wrench[code, lines, j]
        count = ctl.tab_count[code, lines]
    else:                                   # the class sums, kept per (code, lines) in a small cache
        slot = _sum_slot(code, lines, work.pump_key.shape[0])
        key = work.pump_key[slot]
        if key[0] == code and key[1] == lines:
            for j in range(6):
                thrust[j] = work.memo_sum[slot, j]
            count = key[2]
        else:
            count = class_pumps(ctl, work.cls_idx, lines, work.cls_pmask, thrust)
            for j in range(6):
                work.memo_sum[slot, j] = thrust[j]
            key[0], key[1], key[2] = code, lines, count
    t0 = t1 = t2 = t3 = t4 = t5 = 0.0
    same, slot = _same_exceptions(work, n_exc, code, lines) if n_exc > 0 else (False, 0)
    if same:
        es = work.exc_sum[slot]             # the corrections of the last step: the same terms
        t0, t1, t2, t3, t4, t5 = es[0], es[1], es[2], es[3], es[4], es[5]
        count += int(es[6])
    elif n_exc > 0:
        dc = 0
        for i in range(n_exc):
            m, nm, tm = _exception_pumps(ctl, sense, work, i, high)
            if nm == tm:
                continue                    # pumps as its class's: nothing to correct
            for t in range(ctl.mod_face_ptr[m], ctl.mod_face_ptr[m + 1]):
                f = ctl.mod_faces[t]
                c = _face_delta(ctl, f, nm, tm)
                dc += c
                t0, t1, t2, t3, t4, t5 = _add_face(t0, t1, t2, t3, t4, t5, ctl.per_face, f, float(c))
        count += dc
        es = work.exc_sum[slot]
        es[0], es[1], es[2], es[3], es[4], es[5], es[6] = t0, t1, t2, t3, t4, t5, float(dc)
    pa = noise.pa
    F = ctl.face_mod.shape[0]
    if pa > 0.0 and ctl.exact_sums and n_exc == 0 and ctl.face_grp.shape[0] == F:
        # the pumps' wrenches are integers times a power of two (plan.exact_face_units) and every module
        # reads as its class: every pump's change summed in integers, one vector loop over the faces,
        # exactly the float sums below (which remain for the other robots and steps)
        if noise.model == BURST:
            act = work.hit_list
            burst_pass(noise, work, key_a, F, act)
        else:
            act = work.act_draw
            pump_draws(noise, work, key_a, F, act)
        memo = work.memo
        if memo[1] != code or memo[2] != lines:         # the groups' pumps: a function of (code, lines)
            _class_masks(ctl, work, code, high, from_table, work.cls_pmask)
            memo[1], memo[2], memo[3] = code, lines, _group_word(ctl, work.cls_pmask)
        dc, s0, s1, s2, s3, s4, s5 = held_pump_sums(noise, work, ctl.face_int, ctl.face_grp, act, F, np.uint64(memo[3]))
        count += dc
        u = ctl.face_unit
        t0, t1, t2 = t0 + float(s0) * u[0], t1 + float(s1) * u[1], t2 + float(s2) * u[2]
        t3, t4, t5 = t3 + float(s3) * u[3], t4 + float(s4) * u[4], t5 + float(s5) * u[5]
    elif pa > 0.0 and noise.model == BURST:
        # two passes: every pump's burst without a branch (burst_pass), then the corrections in face
        # order, each face's c in {-1, 0, 1} added without a branch (a 0 adds +-0: the same sums)
        act = work.hit_list
        burst_pass(noise, work, key_a, F, act)
        _class_masks(ctl, work, code, high, from_table, work.cls_pmask)
        for f in range(F):
            a = act[f]
            if a > 0:
                cur = _face_pump(ctl, sense, work, f, high, work.cls_pmask)
                c = (a - 1) - cur
                count += c
                t0, t1, t2, t3, t4, t5 = _add_face(t0, t1, t2, t3, t4, t5, ctl.per_face, f, float(c))
    elif pa > 0.0:
        hits, act = work.hit_list, work.act_draw
        pump_draws(noise, work, key_a, F, act)
        _class_masks(ctl, work, code, high, from_table, work.cls_pmask)
        for i in range(nonzero_list(act, F, hits)):
            f = hits[i]                                 # uniform(key_a, f) < pa: replaced
            cur = _face_pump(ctl, sense, work, f, high, work.cls_pmask)
            c = replaced_pump(noise, act[f], cur) - cur
            count += c
            t0, t1, t2, t3, t4, t5 = _add_face(t0, t1, t2, t3, t4, t5, ctl.per_face, f, float(c))
    thrust[0] += t0
    thrust[1] += t1
    thrust[2] += t2
    thrust[3] += t3
    thrust[4] += t4
    thrust[5] += t5
    return count


@njit(cache=True, inline="always")
def _census_pumps(sense, ctl, noise, work, code, lines, key_a, dense, n_exc, thrust):
    """Pump wrench (into thrust) and count with sensor noise, by the exact pump census: the
    classes' census and a correction per exception, or (``dense``) every surface module's pumps;
    then the replaced pumps (actuation noise).  Integers: the same census, so the same wrench, by
    either way."""
    high = lines << (2 * ctl.nf)
    census = work.census
    if dense:
        census_dense(noise, ctl, work, high, key_a, census)
    else:
        cm = work.census_memo
        if work.memo[7] != code or work.memo[8] != lines:
            census_classes(ctl, work.cls_idx, high, cm)
            work.memo[7], work.memo[8] = code, lines
        for i in range(ctl.nf):
            for j in range(4):
                census[i, j] = cm[i, j]
        for i in range(n_exc):
            m, nm, tm = _exception_pumps(ctl, sense, work, i, high)
            if nm == tm:
                continue                    # pumps as its class's: nothing to correct
            for t in range(ctl.mod_face_ptr[m], ctl.mod_face_ptr[m + 1]):
                f = ctl.mod_faces[t]
                census_face(census, ctl, f, _face_delta(ctl, f, nm, tm))
    pa = noise.pa
    if pa > 0.0 and not dense:              # (dense: in census_dense)
        hits, act, F = work.hit_list, work.act_draw, ctl.face_mod.shape[0]
        _class_masks(ctl, work, code, high, False, work.cls_pmask)
        if noise.model == BURST:            # every pump's burst (burst_pass), then the pumps it holds
            burst_pass(noise, work, key_a, F, hits)
            for f in range(F):
                a = hits[f]
                if a > 0:
                    cur = _face_pump(ctl, sense, work, f, high, work.cls_pmask)
                    census_face(census, ctl, f, (a - 1) - cur)
        else:
            pump_draws(noise, work, key_a, F, act)
            for h in range(nonzero_list(act, F, hits)):
                f = hits[h]
                cur = _face_pump(ctl, sense, work, f, high, work.cls_pmask)
                census_face(census, ctl, f, replaced_pump(noise, act[f], cur) - cur)
    return census_wrench(ctl, census, thrust)


@njit(cache=True, inline="always")
def table_control(sense, ctl, g, ranks, thrust):
    """:func:`boolean_control` where no module can read differently from its class (a box
    robot without noise): lines, wrench and pump count straight from the class table."""
    code = plane_ranks(sense, g, ranks)
    lines = ctl.tab_lines[code]
    for j in range(6):
        thrust[j] = ctl.tab_wrench[code, lines, j]
    return ctl.tab_count[code, lines], lines


# :func:`_boolean_control` as a function of its own (the trial loop has its own inlined copy: a call
# passes every array of the scratch, about 100 ns a step).  Compiled from the same Python function,
# not as a wrapper that inlines it: Numba copies an inlined function's IR block by block with its
# whole variable scope each time (quadratic in its size), about 16 s of this function's compile.
# Callers pass ``recording`` as a run-time bool (never a literal), so that every caller shares one
# compiled version (a literal True or False is a type of its own: a compile of its own).
boolean_control = njit(cache=True, _nrt=False)(_boolean_control.py_func)


@njit(cache=True)
def boolean_control_call(sense, geom, ctl, noise, g, key_s, key_a, work, thrust, recording, rec_pumps, rec_d):
    """:func:`boolean_control` as one compiled function (for the probes and tests)."""
    return boolean_control(sense, geom, ctl, noise, g, key_s, key_a, work, thrust, recording, rec_pumps, rec_d)


@njit(cache=True, inline="always")
def _burst_sensors(noise, sense, work, key_s, cls_idx, n_exc):
    """The burst model's sensors at step ``work.burst_k[0]``: each sensor of every module is hit
    w.p. P (:func:`sensor_masks` over ``noise.surf_mod``, which holds every module for this model);
    a hit holds a random value for ``noise.hold`` steps (the state per place j in surf_mod:
    ``work.burst_end`` (bits, N), ``work.burst_val`` (N,)).  Modules with a live burst become
    exceptions."""
    k = work.burst_k[0]
    N = noise.surf_mod.shape[0]
    bits = work.burst_end.shape[0]
    masks, hits = work.dense_pm, work.hit_list
    sensor_masks(noise, key_s, N, masks, work.dense_idx)
    for h in range(nonzero_list(masks, N, hits)):
        j = hits[h]                                     # the sensors e of the module at j are hit
        e = masks[j]
        v = _held_values(key_s, N, j, e)
        for i in range(bits):
            if (e >> i) & 1:
                work.burst_end[i, j] = k + noise.hold
        work.burst_val[j] = (work.burst_val[j] & ~e) | v
        if not work.burst_on[j]:
            work.burst_on[j] = True
            work.burst_act[work.burst_n[0]] = j
            work.burst_n[0] += 1
    i = 0
    while i < work.burst_n[0]:
        j = work.burst_act[i]
        a = 0
        for t in range(bits):
            if work.burst_end[t, j] > k:
                a |= 1 << t
        if a == 0:                                      # every burst of the module is over
            work.burst_on[j] = False
            work.burst_n[0] -= 1
            work.burst_act[i] = work.burst_act[work.burst_n[0]]
            continue
        m = noise.surf_mod[j]
        cur, n_exc = _exception(work, m, sense.mod_class[m], cls_idx, n_exc)
        work.mod_idx[m] = (cur & ~(a << noise.shift)) | ((work.burst_val[j] & a) << noise.shift)
        i += 1
    return n_exc


@njit(cache=True, internal=True)
def _burst_reset(work):
    """No burst at the start of a trial."""
    for t in range(work.burst_end.shape[0]):
        for j in range(work.burst_end.shape[1]):
            work.burst_end[t, j] = 0
    for j in range(work.burst_val.shape[0]):
        work.burst_val[j] = 0
        work.burst_on[j] = False
    work.burst_n[0] = 0
    for f in range(work.pump_end.shape[0]):
        work.pump_end[f] = 0
        work.pump_val[f] = 0


@njit(cache=True, _nrt=False, internal=True)
def true_readings(sense, geom, ctl_face_mod, ctl_face_bit, g, work, rec_d):
    """Noise-free goal reading of each actuated face (F,) into rec_d (for recordings)."""
    ranks = work.ranks
    plane_ranks(sense, g, ranks)
    cls_idx = work.cls_idx
    class_inputs(sense, ranks, cls_idx)
    work.memo[0] = work.memo[1] = -1
    n_exc = occlusion_exceptions(sense, geom, g, cls_idx, work, 0, -1)
    for f in range(ctl_face_mod.shape[0]):
        m = ctl_face_mod[f]
        mi = work.mod_idx[m]
        idx = mi if mi >= 0 else cls_idx[sense.mod_class[m]]
        rec_d[f] = (idx >> (sense.nf + ctl_face_bit[f])) & 1 == 1
    for i in range(n_exc):
        m = work.exc_list[i]
        work.mod_idx[m] = -1
        work.exc_count[sense.mod_class[m]] = 0


@njit(cache=True, _nrt=False)
def fill_table(sense, ctl, ranks, cls_pmask, thrust, tab_cls_idx, tab_lines, tab_wrench, tab_count):
    """The noise-free class evaluation for every plane-rank code (the table that
    :func:`boolean_control` reads when there is one): inputs per class, lines, and
    the class pump sums for every line state.  ``sense``, ``ctl``: the views
    :data:`~mhpsim.engine.plan.ClassSense` and :data:`~mhpsim.engine.plan.ClassControl`; ``ranks`` (nf,),
    ``cls_pmask`` (K,), ``thrust`` (6,): scratch (the parts it reads, not whole structures: each array
    of an argument costs compile time)."""
    nf = sense.nf
    for code in range(tab_lines.shape[0]):
        rest = code
        for i in range(nf):
            ranks[i] = (rest // sense.rank_stride[i]) % (sense.n_planes[i] + 1)
        class_inputs(sense, ranks, tab_cls_idx[code])
        lines = 0
        for k in range(tab_cls_idx.shape[1]):
            if sense.cls_count[k] > 0:
                lines |= ctl.line_table[tab_cls_idx[code, k]]
        tab_lines[code] = lines
        for L in range(tab_count.shape[1]):
            tab_count[code, L] = class_pumps(ctl, tab_cls_idx[code], L, cls_pmask, thrust)
            for j in range(6):
                tab_wrench[code, L, j] = thrust[j]


# ---------------------------------------------------------------- centralized controller
@njit(cache=True, _nrt=False, internal=True)
def central_row_sums(rows, xt0, xt1, xt2, xr0, xr1, xr2):
    """(count, s0..s5): the number of faces whose centralized command (the per-face sum of
    :func:`central_control`, xt0 a0[f] + xt1 a1[f] + xt2 a2[f] + xr0 b0[f] + xr1 b1[f] + xr2 b2[f], in
    floating point, here from ``rows.row_alloc``) is > 0, and the integer sums of their ``face_int``, by rows (``rows``:
    :class:`mhpsim.engine.plan.CentralRows`); count -1 where a term is not finite (the caller then
    takes every face).

    On each row the command is, up to a bound B, the affine function a + b t of the face's place t
    (the side's fitted allocation: within ``dev`` of each entry; the command's own rounding is below
    1e-12 of the entries, which ``dev`` includes, and the fit's evaluation below 1e-12 of the sum of
    its terms' sizes).
    So only the faces where |a + b t| <= 2 B (and one or two more on each side) can differ in sign from it:
    those are computed exactly, face by face, as the per-face loop computes them; the faces beyond are
    on where b (t - t*) > 0 (t* = -a / b), summed at once from the prefix sums ``rows.pre``.  The same
    set of faces as the per-face loop, so the same integers."""
    X = (xt0, xt1, xt2, xr0, xr1, xr2)
    count = s0 = s1 = s2 = s3 = s4 = s5 = 0
    pre, al6, in6 = rows.pre, rows.row_alloc, rows.row_int
    for sd in range(rows.side_ptr.shape[0] - 1):
        fit, dev = rows.fit[sd], rows.dev[sd]
        al = bi = bj = B = sa = sb = 0.0
        for c in range(6):
            al += X[c] * fit[0, c]
            bi += X[c] * fit[1, c]
            bj += X[c] * fit[2, c]
            B += abs(X[c]) * dev[c]
            sa += abs(X[c] * fit[0, c])
            sb += abs(X[c] * fit[1, c]) + abs(X[c] * fit[2, c])
        r0, r1 = rows.side_ptr[sd], rows.side_ptr[sd + 1]
        top = abs(rows.row_ij[r0, 0]) + abs(rows.row_ij[r1 - 1, 0]) + abs(rows.row_ij[r0, 1]) + \
            (rows.row_ptr[r0 + 1] - rows.row_ptr[r0])
        # the fit's evaluation in floating point: below 1e-12 of the sums of its terms' sizes
        B += 1e-12 * (sa + sb * top)
        if not (math.isfinite(al) and math.isfinite(bi) and math.isfinite(bj) and math.isfinite(B)):
            return -1, 0, 0, 0, 0, 0, 0
        ib = 1.0 / bj if bj != 0.0 else 0.0
        for r in range(r0, r1):
            p0, p1 = rows.row_ptr[r], rows.row_ptr[r + 1]
            n = p1 - p0
            a = al + bi * rows.row_ij[r, 0] + bj * rows.row_ij[r, 1]      # at t = 0
            # [lo, hi): the faces taken one by one; before lo and from hi on, the sign of b (t - t*);
            # the window's ends (-a -+ 2 B) / b by the reciprocal (their rounding, far below a face,
            # is covered by the one or two faces more on each side)
            if bj == 0.0:
                lo, hi = (n, n) if abs(a) > 2.0 * B else (0, n)
                up = a > 0.0                                              # the whole row's sign
            else:
                e0, e1 = (-a - 2.0 * B) * ib, (-a + 2.0 * B) * ib
                if e0 > e1:
                    e0, e1 = e1, e0
                lo = 0 if not e0 > 0.0 else (n if e0 >= n else int(e0) - 1)
                hi = n if not e1 < n else (0 if e1 < 0.0 else int(e1) + 2)
                lo, hi = max(lo, 0), min(max(hi, lo), n)
                up = bj > 0.0                                             # on beyond the window
            # [q0, q1): the faces surely on, summed from the prefix sums
            if bj == 0.0:
                q0, q1 = (p0, p1) if up and lo == n else (p1, p1)         # all on, or none surely
            else:
                q0, q1 = (p0 + hi, p1) if up else (p0, p0 + lo)
            if q1 > q0:
                count += q1 - q0
                s0 += pre[q1, 0] - pre[q0, 0]
                s1 += pre[q1, 1] - pre[q0, 1]
                s2 += pre[q1, 2] - pre[q0, 2]
                s3 += pre[q1, 3] - pre[q0, 3]
                s4 += pre[q1, 4] - pre[q0, 4]
                s5 += pre[q1, 5] - pre[q0, 5]
            for t in range(p0 + lo, p0 + hi):
                e = al6[t]                  # face row_face[t]'s allocation: the per-face loop's terms
                cmd = (xt0 * e[0] + xt1 * e[1] + xt2 * e[2]
                       + xr0 * e[3] + xr1 * e[4] + xr2 * e[5])
                if cmd > 0:
                    count += 1
                    s0 += in6[t, 0]
                    s1 += in6[t, 1]
                    s2 += in6[t, 2]
                    s3 += in6[t, 3]
                    s4 += in6[t, 4]
                    s5 += in6[t, 5]
    return count, s0, s1, s2, s3, s4, s5


@njit(cache=True, inline="always")
def central_control(cent, g, prev, first, dt, key_a, pa, pa_bits, pa_half_bits, thrust, pump_on, on_list, model,
                    hold, pump_end, pump_val, k, act, held_key, faces=True):
    """Centralized pumps for one trial-step (docs/controllers.md "Centralized"), then
    actuation noise per pump (``pa``, with its thresholds ``pa_bits``, ``pa_half_bits``:
    :func:`mhpsim.engine.plan.uniform_threshold`); the wrench goes to ``thrust``, each pump's
    state to ``pump_on`` (F,) (``on_list`` (F,): scratch).  Returns the number of active pumps.
    The held model's draws are the trial's: made once into ``act`` (F,) while ``held_key[2]``
    holds their key (``held_key[3]`` = 1; as :func:`pump_draws`).  ``faces`` False: ``pump_on``
    is not needed, and a large box without actuation noise takes its pumps by rows
    (:func:`central_row_sums`: the same pumps, so the same count and wrench)."""
    e0, e1, e2 = g[0], g[1], g[2]
    if cent.dim == 2:
        e2 = 0.0
    nrm = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    dn = nrm if nrm > 0 else 1.0
    u0, u1, u2 = e0 / dn, e1 / dn, e2 / dn
    # axis = (-X1) x u, angle = atan2(|axis|, (-X1) . u)
    ax0 = 0.0 * u2 - 0.0 * u1
    ax1 = 0.0 * u0 - (-1.0) * u2
    ax2 = (-1.0) * u1 - 0.0 * u0
    s = math.sqrt(ax0 * ax0 + ax1 * ax1 + ax2 * ax2)
    c = u0 * -1.0 + u1 * 0.0 + u2 * 0.0
    ang = math.atan2(s, c)
    if s > 1e-12:
        n0, n1, n2 = ax0 / s, ax1 / s, ax2 / s
    else:
        n0, n1, n2 = 0.0, 0.0, 1.0
    r0, r1, r2 = n0 * ang, n1 * ang, n2 * ang
    if cent.dim == 2:
        r0 = 0.0
        r1 = 0.0
    if first:
        dt0 = dt1 = dt2 = dr0 = dr1 = dr2 = 0.0
    else:
        dt0, dt1, dt2 = (e0 - prev[0]) / dt, (e1 - prev[1]) / dt, (e2 - prev[2]) / dt
        dr0, dr1, dr2 = (r0 - prev[3]) / dt, (r1 - prev[4]) / dt, (r2 - prev[5]) / dt
    prev[0], prev[1], prev[2], prev[3], prev[4], prev[5] = e0, e1, e2, r0, r1, r2
    tau_t, tau_r, Lam = cent.tau_t, cent.tau_r, cent.lam_length
    xt0, xt1, xt2 = e0 + tau_t * dt0, e1 + tau_t * dt1, e2 + tau_t * dt2
    xr0, xr1, xr2 = Lam * (r0 + tau_r * dr0), Lam * (r1 + tau_r * dr1), Lam * (r2 + tau_r * dr2)
    # three loops: the commands (branch-free, vectorized), the actuation noise (the draws of
    # actuation_draws: element f of the stream, its top 53 bits against the thresholds of pa and
    # pa / 2, which are uniform(key_a, f) < pa and >= pa / 2 exactly), then the wrench in face order
    Ap, Bp = cent.a_pinv, cent.b_pinv
    F = Ap.shape[1]
    a0, a1, a2, b0, b1, b2 = Ap[0], Ap[1], Ap[2], Bp[0], Bp[1], Bp[2]
    if not faces and pa == 0.0 and cent.exact_sums and cent.rows.row_face.shape[0] > 0:
        count, s0, s1, s2, s3, s4, s5 = central_row_sums(cent.rows, xt0, xt1, xt2, xr0, xr1, xr2)
        if count >= 0:
            u = cent.face_unit
            thrust[0], thrust[1], thrust[2] = float(s0) * u[0], float(s1) * u[1], float(s2) * u[2]
            thrust[3], thrust[4], thrust[5] = float(s3) * u[3], float(s4) * u[4], float(s5) * u[5]
            return count
    for f in range(np.uint64(F)):
        cmd = (xt0 * a0[f] + xt1 * a1[f] + xt2 * a2[f]
               + xr0 * b0[f] + xr1 * b1[f] + xr2 * b2[f])
        pump_on[f] = np.int64(cmd > 0)
    if pa > 0.0 and model == BURST:
        # a hit (re)starts the pump's burst holding the drawn state (int32 state, as census_dense)
        k32, until = np.int32(k), np.int32(k + hold)
        z = key_a
        for f in range(np.uint64(F)):
            b = mix(z) >> _U11
            z += _GOLDEN
            end, val = burst_update(pump_end[f], pump_val[f], b, pa_bits, pa_half_bits, until)
            pump_end[f], pump_val[f] = end, val
            on = pump_on[f]
            pump_on[f] = on + np.int64(end > k32) * (val - on)
    elif pa > 0.0 and model == HELD:
        held_draws_into(pa_bits, pa_half_bits, held_key, key_a, F, act)
        for f in range(np.uint64(F)):
            pump_on[f] = replaced_state(model, act[f], pump_on[f])
    elif pa > 0.0:
        z = key_a
        for f in range(np.uint64(F)):
            b = mix(z) >> _U11
            z += _GOLDEN
            pump_on[f] = replaced_state(model, actuation_draw(b, pa_bits, pa_half_bits), pump_on[f])
    if cent.exact_sums:                 # integers (plan.exact_face_units): the same sums, a vector loop
        W, u = cent.face_int, cent.face_unit
        count = s0 = s1 = s2 = s3 = s4 = s5 = 0
        for f in range(np.uint64(F)):
            on = pump_on[f]
            count += on
            s0, s1, s2, s3, s4, s5 = _add_face_int(s0, s1, s2, s3, s4, s5, W, f, np.int32(on))
        thrust[0], thrust[1], thrust[2] = float(s0) * u[0], float(s1) * u[1], float(s2) * u[2]
        thrust[3], thrust[4], thrust[5] = float(s3) * u[3], float(s4) * u[4], float(s5) * u[5]
        return count
    # else the wrench: the active pumps' rows in face order (the other faces' terms are zeros, which
    # change no sum that starts at +0), listed without a branch into on_list (F,)
    count = nonzero_list(pump_on, F, on_list)
    t0 = t1 = t2 = t3 = t4 = t5 = 0.0
    for i in range(count):
        t0, t1, t2, t3, t4, t5 = _add_face(t0, t1, t2, t3, t4, t5, cent.per_face, on_list[i], 1.0)
    thrust[0], thrust[1], thrust[2], thrust[3], thrust[4], thrust[5] = t0, t1, t2, t3, t4, t5
    return count


# ---------------------------------------------------------------- quasi-static motion (docs/analysis.md)
@njit(cache=True, inline="always")
def _free(dim, i):
    """The i-th free twist component: all six in 3D; v1, v2, w3 in 2D."""
    if dim == 2:
        return 0 if i == 0 else (1 if i == 1 else 5)
    return i


@njit(cache=True, inline="always")
def _residual(drag, memo, W, x, dim, n, out):
    d = drag_wrench(drag, memo, x[0], x[1], x[2], x[3], x[4], x[5])
    for i in range(n):
        c = _free(dim, i)
        out[i] = d[c] + W[c]


@njit(cache=True, internal=True)
def _solve_linear(A, b, n, dx, piv):
    """dx = -A^-1 b by Gaussian elimination with partial pivoting (n <= 6, A and b are
    overwritten); a vanishing pivot leaves its component at 0."""
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale = max(scale, abs(A[i, j]))
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        piv[c] = abs(A[p, c]) > 1e-14 * scale
        if not piv[c]:
            continue
        if p != c:
            for j in range(n):
                A[c, j], A[p, j] = A[p, j], A[c, j]
            b[c], b[p] = b[p], b[c]
        for r in range(c + 1, n):
            m = A[r, c] / A[c, c]
            for j in range(c, n):
                A[r, j] -= m * A[c, j]
            b[r] -= m * b[c]
    for c in range(n - 1, -1, -1):          # back substitution for y = A^-1 b, then dx = -y
        if not piv[c]:
            dx[c] = 0.0
            continue
        t = b[c]
        for j in range(c + 1, n):
            t -= A[c, j] * dx[j]
        dx[c] = t / A[c, c]
    for c in range(n):
        dx[c] = -dx[c]


@njit(cache=True, internal=True)
def _solve_least_squares(J, f, n, dx, A, b, piv):
    """dx minimising |J dx + f| (regularised normal equations, so a singular J gives the
    small step lstsq would)."""
    tr = 0.0
    for i in range(n):
        for j in range(n):
            t = 0.0
            for k in range(n):
                t += J[k, i] * J[k, j]
            A[i, j] = t
        t = 0.0
        for k in range(n):
            t += J[k, i] * f[k]
        b[i] = t
        tr += A[i, i]
    mu = 1e-13 * tr / n + 1e-300
    for i in range(n):
        A[i, i] += mu
    _solve_linear(A, b, n, dx, piv)


@njit(cache=True)
def terminal_twist(drag, memo, axis_res, dim, W, twist, ws, wm):
    """Body-frame twist (v, w) (6,) at which drag balances the wrench W (6,): damped
    Newton from the axis-by-axis solution (central-difference Jacobian, backtracking).
    Returns False if it did not converge.  2D: only v1, v2, w3 are free.
    Scratch: ``ws`` (64,), ``wm`` (12, 6)."""
    scale = 0.0
    for j in range(6):
        twist[j] = 0.0
        scale = max(scale, abs(W[j]))
    if scale == 0.0:
        return True
    n = 3 if dim == 2 else 6
    x, f, fp, fm, ft, dx, xt, b = ws[0:6], ws[6:12], ws[12:18], ws[18:24], ws[24:30], ws[30:36], ws[36:42], ws[42:48]
    piv = ws[48:54]
    J, A = wm[0:6], wm[6:12]
    for j in range(6):
        x[j] = 0.0
    for i in range(n):
        c = _free(dim, i)
        w_c = W[c]
        x[c] = math.copysign(math.sqrt(abs(w_c) / axis_res[c]), w_c) if w_c != 0 else 0.0
    _residual(drag, memo, W, x, dim, n, f)
    for _ in range(200):
        err = 0.0
        for i in range(n):
            err = max(err, abs(f[i]))
        if err <= 1e-11 * scale:
            for j in range(6):
                twist[j] = x[j]
            return True
        xmax = 0.0
        for i in range(n):
            xmax = max(xmax, abs(x[_free(dim, i)]))
        h = 1e-7 * (xmax + 1e-12)
        for k in range(n):
            c = _free(dim, k)
            x[c] += h
            _residual(drag, memo, W, x, dim, n, fp)
            x[c] -= 2 * h
            _residual(drag, memo, W, x, dim, n, fm)
            x[c] += h
            for i in range(n):
                J[i, k] = (fp[i] - fm[i]) / (2 * h)
        _solve_least_squares(J, f, n, dx, A, b, piv)
        step = 1.0
        for _ in range(30):
            for j in range(6):
                xt[j] = x[j]
            for i in range(n):
                xt[_free(dim, i)] = x[_free(dim, i)] + step * dx[i]
            _residual(drag, memo, W, xt, dim, n, ft)
            et = 0.0
            for i in range(n):
                et = max(et, abs(ft[i]))
            if et <= (1 - 1e-4 * step) * err:
                break
            step *= 0.5
        for j in range(6):
            x[j] = xt[j]
        for i in range(n):
            f[i] = ft[i]
    return False


@njit(cache=True, internal=True)
def quasi_static_step(body, drag, memo, axis_res, thrust, x, v, q, w, R, cache, cache_n, ws, wm):
    """One control period at the terminal twist of ``thrust``: x += dt R v_b; q = normalise(q (1, dt w / 2)).
    ``cache`` (C, 12): wrenches already solved and their twists (``cache_n`` (1,) entries used)."""
    C = cache.shape[0]
    found = -1
    for i in range(min(cache_n[0], C)):
        same = True
        for j in range(6):
            if cache[i, j] != thrust[j]:
                same = False
                break
        if same:
            found = i
            break
    if found < 0:
        found = cache_n[0] % C
        tw = ws[56:62]
        if not terminal_twist(drag, memo, axis_res, body.dim, thrust, tw, ws, wm):
            return False
        for j in range(6):
            cache[found, j] = thrust[j]
            cache[found, 6 + j] = tw[j]
        cache_n[0] += 1
    for j in range(3):
        w[j] = cache[found, 9 + j]
    vb0, vb1, vb2 = cache[found, 6], cache[found, 7], cache[found, 8]
    for j in range(3):
        v[j] = R[j, 0] * vb0 + R[j, 1] * vb1 + R[j, 2] * vb2
    h = body.dt
    for j in range(3):
        x[j] = x[j] + h * v[j]
    hh = 0.5 * h
    b1, b2, b3 = hh * w[0], hh * w[1], hh * w[2]
    pw, px, py, pz = q[0], q[1], q[2], q[3]
    qw = pw * 1.0 - px * b1 - py * b2 - pz * b3
    qx = pw * b1 + px * 1.0 + py * b3 - pz * b2
    qy = pw * b2 - px * b3 + py * 1.0 + pz * b1
    qz = pw * b3 + px * b2 - py * b1 + pz * 1.0
    nrm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    q[0], q[1], q[2], q[3] = qw / nrm, qx / nrm, qy / nrm, qz / nrm
    return True


# ---------------------------------------------------------------- goal motion (docs/model.md "Moving goals")
@njit(cache=True, inline="always")
def _random_unit(key, dim, u):
    """A uniform random unit vector (2D: in the X1-X2 plane) from a stream's first elements."""
    if dim == 2:
        phi = 2.0 * math.pi * uniform(key, 0)
        u[0], u[1], u[2] = math.cos(phi), math.sin(phi), 0.0
    else:
        z = 2.0 * uniform(key, 0) - 1.0
        phi = 2.0 * math.pi * uniform(key, 1)
        r = math.sqrt(max(0.0, 1.0 - z * z))
        u[0], u[1], u[2] = r * math.cos(phi), r * math.sin(phi), z


@njit(cache=True, inline="always")
def _goal_start(motion, body, work, seed, trial, moving):
    """The goal at t = 0 into ``work.goal_w``, its heading into ``work.goal_u``; waypoint 0.
    ``moving``: a constant, False only in a kernel for goals that stay (:func:`_contact_check`)."""
    work.goal_i[0] = 0
    for j in range(3):
        work.goal_w[j] = body.goal[j]
        work.goal_u[j] = motion.direction[j]
    if moving and motion.random_direction:
        key = stream_key(seed, trial, 0, GOAL)
        work.goal_key[0] = key
        _random_unit(key, body.dim, work.goal_u)


@njit(cache=True, inline="always")
def _goal_step(motion, body, work, k):
    """Move ``work.goal_w`` to its position at step k >= 1 (static and waypoint goals stay)."""
    kind = motion.kind
    gw, u = work.goal_w, work.goal_u
    if kind == LINEAR:
        t = k * body.dt
        for j in range(3):
            gw[j] = body.goal[j] + motion.speed * t * u[j]
    elif kind == CIRCLE:
        a = motion.omega * (k * body.dt)
        ca, sa = math.cos(a) - 1.0, math.sin(a)
        for j in range(3):
            gw[j] = body.goal[j] + motion.radius * (ca * motion.e1[j] + sa * motion.e2[j])
    elif kind == RANDOM_WALK:
        h = motion.speed * body.dt
        for j in range(3):
            gw[j] += h * u[j]
        # turn by the fixed angle delta towards a random tangent direction
        c, s = motion.cos_turn, motion.sin_turn
        u0, u1, u2 = u[0], u[1], u[2]
        if body.dim == 2:                       # left or right: element k + 1
            sg = s if uniform(work.goal_key[0], k + 1) < 0.5 else -s
            n0, n1, n2 = c * u0 - sg * u1, c * u1 + sg * u0, 0.0
        else:
            cp, sp = _turn_direction(work.goal_key[0], k)
            sign = 1.0 if u2 >= 0.0 else -1.0   # tangent basis of u (Duff et al. 2017)
            a_ = -1.0 / (sign + u2)
            b_ = u0 * u1 * a_
            t0 = cp * (1.0 + sign * u0 * u0 * a_) + sp * b_
            t1 = cp * (sign * b_) + sp * (sign + u1 * u1 * a_)
            t2 = cp * (-sign * u0) + sp * (-u1)
            n0, n1, n2 = c * u0 + s * t0, c * u1 + s * t1, c * u2 + s * t2
        # |n| = 1 up to rounding: one Newton step of 1/sqrt keeps u a unit vector
        f = 1.5 - 0.5 * (n0 * n0 + n1 * n1 + n2 * n2)
        u[0], u[1], u[2] = n0 * f, n1 * f, n2 * f


@njit(cache=True, inline="always")
def _turn_direction(key, k):
    """(cos phi, sin phi) of a uniform angle phi for the 3D random walk's turn at step k, without
    trigonometry: a point (a, b) uniform in the unit disc (pairs of elements 2^21 (k + 1) + 2i,
    + 1 of the trial's GOAL stream, i = 0, 1, ... until one lies inside), phi twice its angle."""
    e = np.uint64(k + 1) << np.uint64(21)
    while True:
        a = 2.0 * uniform(key, e) - 1.0
        b = 2.0 * uniform(key, e + np.uint64(1)) - 1.0
        r2 = a * a + b * b
        if 0.0 < r2 < 1.0:
            return (a * a - b * b) / r2, 2.0 * a * b / r2
        e += np.uint64(2)


@njit(cache=True, _nrt=False)
def face1_touches(geom, g, radius):
    """Whether face 1 (the -X1 side) is among the contact faces for the body-frame goal g (3,)
    in contact (its distance to the robot at most ``radius``):
    an outer -X1 module face contains the robot's closest point to g and g is not behind it
    (the rule of :func:`mhpsim.physics.contact.contact_faces`, tolerance 1e-9 of the size)."""
    lo, hi = geom.lo, geom.hi
    tol = 1e-9 * max(1.0, 0.5 * max(hi[0] - lo[0], max(hi[1] - lo[1], hi[2] - lo[2])))
    if geom.is_box:
        return g[0] <= lo[0] + tol
    s = geom.module_size
    cl = geom.com_lattice
    e0, e1, e2 = geom.grid.shape
    # the closest point: over the cells near g (the contact distance is at most the goal radius)
    best, p0, p1, p2 = np.inf, 0.0, 0.0, 0.0
    span = 1.0 + radius / s
    g0, g1, g2 = g[0] / s + cl[0], g[1] / s + cl[1], g[2] / s + cl[2]
    for a in range(max(int(math.floor(g0 - span)), 0), min(int(math.floor(g0 + span)), e0 - 1) + 1):
        for b in range(max(int(math.floor(g1 - span)), 0), min(int(math.floor(g1 + span)), e1 - 1) + 1):
            for c in range(max(int(math.floor(g2 - span)), 0), min(int(math.floor(g2 + span)), e2 - 1) + 1):
                if geom.grid[a, b, c]:
                    l0, l1, l2 = (a - cl[0]) * s, (b - cl[1]) * s, (c - cl[2]) * s
                    dd = _box_dist(l0, l1, l2, l0 + s, l1 + s, l2 + s, g)
                    if dd < best:
                        best = dd
                        p0 = min(max(g[0], l0), l0 + s)
                        p1 = min(max(g[1], l1), l1 + s)
                        p2 = min(max(g[2], l2), l2 + s)
    if not g[0] <= p0 + tol:
        return False
    u = p0 / s + cl[0]
    ia = int(math.floor(u + 0.5))
    if abs(u - ia) * s > tol or ia < 0 or ia >= e0:
        return False
    v1, v2 = p1 / s + cl[1], p2 / s + cl[2]
    t1, t2 = tol / s, tol / s
    for b in range(int(math.floor(v1 - t1)), int(math.floor(v1 + t1)) + 1):
        for c in range(int(math.floor(v2 - t2)), int(math.floor(v2 + t2)) + 1):
            if 0 <= b < e1 and 0 <= c < e2 and geom.grid[ia, b, c] and (ia == 0 or not geom.grid[ia - 1, b, c]):
                return True
    return False


# ---------------------------------------------------------------- trial loops
@njit(cache=True, inline="always")
def _goal_in_body(work):
    gw, x = work.goal_w, work.x
    work.rel[0], work.rel[1], work.rel[2] = gw[0] - x[0], gw[1] - x[1], gw[2] - x[2]
    apply_t(work.R, work.rel, work.g)


@njit(cache=True, inline="always")
def _noise_key(noise, seed, trial, k, stream, held_stream):
    """The key of a step's noise: the step's own stream, or (held) the trial's step-0 stream."""
    if noise.model == HELD:
        return stream_key(seed, trial, 0, held_stream)
    return stream_key(seed, trial, k, stream)


@njit(cache=True, inline="always")
def _contact_check(body, geom, motion, work, out, seed, trial, b, k, moving):
    """The goal at step k (moving goals), R(q) into ``work.R``, the goal in the body frame into
    ``work.g``, then the contact check at t = k dt; True (outcome written) if the trial ends
    here: contact (of the last waypoint, or a touch by a face other than 1), or k = n_steps.

    ``moving``: a constant (True, or False in a kernel only for goals that stay,
    :data:`run_table_static`): Numba prunes the moving goals' code before typing where it is False
    (compile time, docs/performance.md "A first run's compile time")."""
    if moving and k > 0 and motion.kind != STATIC:
        _goal_step(motion, body, work, k)
    rot_matrix(work.q, work.R)
    _goal_in_body(work)
    dist = goal_distance_near(geom, work.g, body.goal_radius)
    hit = dist <= body.goal_radius
    while moving and hit and motion.kind == WAYPOINTS and face1_touches(geom, work.g, body.goal_radius):
        i = work.goal_i[0]
        out.goal_steps[b, i] = k
        out.goals_reached[b] = i + 1
        if i + 1 == motion.waypoints.shape[0]:
            break                                  # the course is complete
        work.goal_i[0] = i + 1                     # the goal moves on; sense the next one
        for j in range(3):
            work.goal_w[j] = motion.waypoints[i + 1, j]
        _goal_in_body(work)
        dist = goal_distance_near(geom, work.g, body.goal_radius)
        hit = dist <= body.goal_radius
    if hit or k == body.n_steps:
        _finish(out, geom, b, k, hit, dist, work.g)
        return True
    return False


@njit(cache=True, inline="always")
def _finish(out, geom, b, k, hit, dist, g):
    out.done_step[b] = k
    out.reached[b] = hit
    out.final_dist[b] = dist if hit else goal_distance_far(geom, g)
    out.final_g[b, 0], out.final_g[b, 1], out.final_g[b, 2] = g[0], g[1], g[2]


@njit(cache=True, inline="always")
def _record_state(rec, b, j, x, v, q, w, gw):
    rec.valid[b, j] = True
    for i in range(3):
        rec.goal[b, j, i] = gw[i]
        rec.pos[b, j, i] = x[i]
        rec.vel[b, j, i] = v[i]
        rec.omega[b, j, i] = w[i]
    for i in range(4):
        rec.quat[b, j, i] = q[i]


@njit(cache=True, inline="always")
def _non_finite(out, b, k, x):
    if math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2]):
        return False
    out.status[b] = NON_FINITE
    out.done_step[b] = k
    out.reached[b] = False
    out.final_dist[b] = np.nan
    return True


@njit(cache=True, inline="always")
def _start_trial(motion, body, work, seed, trials, q0, b, out, moving):
    """At rest at the origin in orientation q0[b], the goal at its start; an empty quasi-static cache.
    ``moving``: as for :func:`_contact_check`."""
    _goal_start(motion, body, work, seed, trials[b], moving)
    out.goals_reached[b] = 0
    work.qs_n[0] = 0
    work.mem[0] = work.mem[1]
    for o in range(work.occ_witness.shape[0]):
        work.occ_witness[o] = -1
    for j in range(3):
        work.x[j] = 0.0
        work.v[j] = 0.0
        work.w[j] = 0.0
    for j in range(4):
        work.q[j] = q0[b, j]
    out.status[b] = OK


@njit(cache=True, inline="always")
def _advance(body, drag, axis_res, thrust, work, out, b, k):
    """One control period of motion (dynamics, or quasi-static); False if the trial stops."""
    if body.quasi_static:
        if not quasi_static_step(body, drag, work.drag_memo, axis_res, thrust, work.x, work.v, work.q, work.w, work.R,
                                 work.qs_cache, work.qs_n, work.qs_ws, work.qs_wm):
            out.status[b] = NO_TWIST
            return False
    else:
        integrate(body, drag, work.drag_memo, thrust, work.x, work.v, work.q, work.w, work.R)
    return not _non_finite(out, b, k, work.x)


@njit(cache=True, inline="always")
def _step_start(noise, work, rec, seed, trial, k):
    """The start of control step k of a trial: (recording this step?, sensor key, actuation key)."""
    work.burst_k[0] = k
    key_s = _noise_key(noise, seed, trial, k, SENSOR_GROUPED, HELD_SENSOR_GROUPED) if noise.ps > 0.0 else np.uint64(0)
    key_a = _noise_key(noise, seed, trial, k, ACTUATION, HELD_ACTUATION) if noise.pa > 0.0 else np.uint64(0)
    return rec.stride > 0 and k % rec.stride == 0, key_s, key_a


@njit(cache=True, inline="always")
def _record_step(rec, work, b, k, lines):
    """Step k of trial b into the recording: the body, the pumps and readings of ``work`` (unless the
    recording has no face columns: poses only), the lines."""
    j = k // rec.stride
    _record_state(rec, b, j, work.x, work.v, work.q, work.w, work.goal_w)
    for f in range(rec.pumps.shape[2]):         # none in a recording of poses only
        rec.pumps[b, j, f] = work.rec_pumps[f]
        rec.d[b, j, f] = work.rec_d[f]
    for ln in range(rec.lines.shape[2]):
        rec.lines[b, j, ln] = (lines >> ln) & 1 == 1


@njit(cache=True, nogil=True, _nrt=False)
def run_boolean(body, motion, drag, axis_res, geom, sense, ctl, noise, work, seed, trials, q0, out, rec):
    """Run Boolean-controller trials ``trials`` (B,) from orientations q0 (B, 4).

    Writes ``out`` (per trial: done_step, reached, final_dist, pump_count, final_g,
    status) and, when ``rec.stride > 0``, every ``rec.stride``-th control step into
    ``rec`` (its first axis is the trial; the faces' pumps and readings only where ``rec.pumps``
    has a column per face, not in a recording of poses only, whose steps then take the paths of an
    unrecorded run: the same trials either way).  ``motion``: how the goal moves
    (:class:`mhpsim.engine.plan.Motion`).  ``work``: all scratch (:func:`mhpsim.engine.plan.new_work`),
    so the loop allocates nothing and is compiled without reference counting.
    With ``body.quasi_static`` the robot moves at the terminal twist of each step's
    wrench (``axis_res`` (6,): drag at unit speed along each body axis, the solver's start).
    """
    # no exception is possible (a box, no noise): the table alone, without boolean_control's call
    table_only = ctl.has_table and sense.occ_mod.shape[0] == 0 and noise.ps == 0.0 and noise.pa == 0.0
    # the held model's draws are the trial's: the control of a step a function of (rank code, state)
    held = noise.model == HELD and (noise.ps > 0.0 or noise.pa > 0.0) and sense.occ_mod.shape[0] == 0
    for b in range(trials.shape[0]):
        _start_trial(motion, body, work, seed, trials, q0, b, out, True)
        if noise.model == BURST:
            _burst_reset(work)
        count = 0
        for k in range(body.n_steps + 1):
            if _contact_check(body, geom, motion, work, out, seed, trials[b], b, k, True):
                break
            recording, key_s, key_a = _step_start(noise, work, rec, seed, trials[b], k)
            faces = recording and rec.pumps.shape[2] > 0    # each face's pump and reading too
            if table_only and not faces:
                n_on, lines = table_control(sense, ctl, work.g, work.ranks, work.thrust)
            elif held and not faces:
                n_on, lines = held_control(sense, geom, ctl, noise, work.g, key_s, key_a, work, work.thrust, faces)
            else:
                n_on, lines = _boolean_control(sense, geom, ctl, noise, work.g, key_s, key_a, work, work.thrust,
                                               faces, work.rec_pumps, work.rec_d)
            if recording:
                _record_step(rec, work, b, k, lines)
            count += n_on
            if not _advance(body, drag, axis_res, work.thrust, work, out, b, k):
                break
        out.pump_count[b] = count


def _table_kernel(moving):
    """:func:`run_boolean` for the commonest mode, where no module can read differently from its
    class (a Boolean controller with a class table on a box robot, no noise), with dynamics (not
    quasi-static) and no recording: each step's lines, wrench and pump count come straight from the
    class table (:func:`table_control`), the same arithmetic as run_boolean's table path.  A kernel of
    its own so that such a run compiles none of the noise, sight-line, recording, quasi-static and
    drag-column code (docs/performance.md "A first run's compile time").  The arguments are run_boolean's less
    ``axis_res``, ``noise`` and ``rec``, and ``sense``, ``ctl`` and ``work`` are the views
    :data:`~mhpsim.engine.plan.TableSense`, :data:`~mhpsim.engine.plan.TableControl` and
    :data:`~mhpsim.engine.plan.TableWork`, the parts it reads (every array of an argument costs
    compile time: the Python wrapper unboxes each).  :meth:`mhpsim.engine.plan.Plan.kernel_for` picks it, for robots without drag
    columns only (:func:`box_drag_wrench`): :data:`run_table` (``moving`` True) for a goal that moves,
    :data:`run_table_static` (False: none of the moving goals' code) for one that stays.  ``moving`` is
    a closure constant, part of Numba's cache key, so the two are cached apart."""
    @njit(cache=True, nogil=True, _nrt=False)
    def run_table(body, motion, drag, geom, sense, ctl, work, seed, trials, q0, out):
        for b in range(trials.shape[0]):
            _start_trial(motion, body, work, seed, trials, q0, b, out, moving)
            count = 0
            for k in range(body.n_steps + 1):
                if _contact_check(body, geom, motion, work, out, seed, trials[b], b, k, moving):
                    break
                n_on, lines = table_control(sense, ctl, work.g, work.ranks, work.thrust)
                count += n_on
                integrate(body, drag, work.drag_memo, work.thrust, work.x, work.v, work.q, work.w, work.R, True)
                if _non_finite(out, b, k, work.x):
                    break
            out.pump_count[b] = count
    run_table.__doc__ = _table_kernel.__doc__
    return run_table


#: the table kernel (:func:`_table_kernel`) for any goal motion, and for a goal that stays
run_table = _table_kernel(True)
run_table_static = _table_kernel(False)


@njit(cache=True, nogil=True, _nrt=False)
def run_central(body, motion, drag, axis_res, geom, sense, cent, noise, work, seed, trials, q0, out, rec):
    """As :func:`run_boolean`, for the centralized controller (``cent``)."""
    g, thrust, prev = work.g, work.thrust, work.prev
    F = cent.face_mod.shape[0]
    pump_on, rd = work.pump_on, work.rec_d
    x, v, w, q = work.x, work.v, work.w, work.q
    key_a = np.uint64(0)
    for b in range(trials.shape[0]):
        _start_trial(motion, body, work, seed, trials, q0, b, out, True)
        if noise.model == BURST:
            _burst_reset(work)
        count = 0
        for k in range(body.n_steps + 1):
            if _contact_check(body, geom, motion, work, out, seed, trials[b], b, k, True):
                break
            if noise.pa > 0.0:
                key_a = _noise_key(noise, seed, trials[b], k, ACTUATION, HELD_ACTUATION)
            faces = rec.stride > 0 and k % rec.stride == 0 and rec.pumps.shape[2] > 0   # each pump's state recorded
            count += central_control(cent, g, prev, k == 0, body.dt, key_a, noise.pa, noise.pa_bits,
                                     noise.pa_half_bits, thrust, pump_on, work.hit_list,
                                     noise.model, noise.hold, work.pump_end, work.pump_val, k, work.act_draw,
                                     work.held_key, faces)
            if rec.stride > 0 and k % rec.stride == 0:
                j = k // rec.stride
                _record_state(rec, b, j, x, v, q, w, work.goal_w)
                if rec.pumps.shape[2] > 0:          # not a recording of poses only
                    true_readings(sense, geom, cent.face_mod, cent.face_bit, g, work, rd)
                    for f in range(F):
                        rec.pumps[b, j, f] = pump_on[f] == 1
                        rec.d[b, j, f] = rd[f]
            if not _advance(body, drag, axis_res, thrust, work, out, b, k):
                break
        out.pump_count[b] = count


@njit(cache=True)
def sample_boolean_control(sense, geom, ctl, noise, work, g, seed, trials, step, count_out, lines_out, thrust_out,
                           recording):
    """:func:`boolean_control` for many trials at one step and one body-frame goal g (3,) (for tests).
    ``recording``: pass it from Python (a run-time bool; see :data:`boolean_control`)."""
    F = ctl.face_mod.shape[0]
    rp = np.zeros(F, np.bool_)
    rd = np.zeros(F, np.bool_)
    for b in range(trials.shape[0]):
        work.occ_witness[:] = -1
        work.mem[0] = work.mem[1]                   # (a state copied from the lines: its initial value)
        if noise.model == BURST:                    # a fresh trial at this step: no burst yet
            _burst_reset(work)
            work.burst_k[0] = step
        key_s = _noise_key(noise, seed, trials[b], step, SENSOR_GROUPED, HELD_SENSOR_GROUPED)
        key_a = _noise_key(noise, seed, trials[b], step, ACTUATION, HELD_ACTUATION)
        c, ln = boolean_control(sense, geom, ctl, noise, g, key_s, key_a, work, thrust_out[b], recording, rp, rd)
        count_out[b] = c
        lines_out[b] = ln


@njit(cache=True)
def boolean_at(sense, geom, ctl, noise, work, goals, max_steps, wrench_out, count_out, lines_out, pumps_out, d_out,
               settle_out, recording):
    """Noise-free :func:`boolean_control` at body-frame goals (B, 3): wrench (B, 6), count (B,),
    lines (B,), pumps (B, F), goal readings (B, F).  A controller whose state copies its lines
    repeats the step with the goal held, from its initial state, until the state repeats
    (``settle_out[b]``: the steps that took, -1 if not within ``max_steps``); the outputs are those
    of the settled step (a reactive controller: the first step, settle 0).  ``recording``: True,
    passed from Python (a run-time bool; see :data:`boolean_control`)."""
    key = np.uint64(0)
    for b in range(goals.shape[0]):
        work.occ_witness[:] = -1                # each goal on its own (no history)
        work.mem[0] = work.mem[1]
        settle_out[b] = -1
        for it in range(max(max_steps, 1)):
            before = work.mem[0]
            c, ln = boolean_control(sense, geom, ctl, noise, goals[b], key, key, work, wrench_out[b], recording,
                                    pumps_out[b], d_out[b])
            count_out[b] = c
            lines_out[b] = ln
            if work.mem[0] == before:
                settle_out[b] = it
                break


@njit(cache=True)
def central_at(sense, geom, cent, work, goals, dt, wrench_out, count_out, pumps_out, d_out):
    """:func:`central_control` at its first step (no rates) for body-frame goals (B, 3)."""
    prev = np.zeros(6)
    F = cent.face_mod.shape[0]
    on = np.zeros(F, np.int64)
    for b in range(goals.shape[0]):
        work.occ_witness[:] = -1
        count_out[b] = central_control(cent, goals[b], prev, True, dt, np.uint64(0), 0.0, np.uint64(0),
                                       np.uint64(0), wrench_out[b], on, work.hit_list, REPLACE, 0, work.pump_end,
                                       work.pump_val, 0, work.act_draw, work.held_key)
        for f in range(F):
            pumps_out[b, f] = on[f] == 1
        true_readings(sense, geom, cent.face_mod, cent.face_bit, goals[b], work, d_out[b])


@njit(cache=True)
def goal_distances(geom, goals, out):
    """:func:`goal_distance_far` for many body-frame goals (B, 3) into out (B,)."""
    for b in range(goals.shape[0]):
        out[b] = goal_distance_far(geom, goals[b])


# ---------------------------------------------------------------- step-level interface (mhpsim.envs)
@njit(cache=True)
def env_start(body, motion, geom, sense, work, out, seed, trials, q0, face_mod, face_bit, obs):
    """Start trial trials[0] from q0[0]; the contact check at t = 0; goal readings into obs (F,).
    Returns True if the trial is over already (it cannot be for a valid distance)."""
    _start_trial(motion, body, work, seed, trials, q0, np.int64(0), out, True)
    done = _contact_check(body, geom, motion, work, out, seed, trials[0], 0, 0, True)
    true_readings(sense, geom, face_mod, face_bit, work.g, work, obs)
    return done


@njit(cache=True)
def env_step(body, motion, drag, axis_res, geom, sense, work, out, seed, trials, k, per_face, action, face_mod,
             face_bit, obs):
    """Apply the pump bits ``action`` (F,) for one control period after step k, then the contact
    check at step k + 1 and the goal readings into obs.  Returns (done, active pumps)."""
    t0 = t1 = t2 = t3 = t4 = t5 = 0.0
    n_on = 0
    for f in range(action.shape[0]):
        if action[f]:
            n_on += 1
            t0, t1, t2, t3, t4, t5 = _add_face(t0, t1, t2, t3, t4, t5, per_face, f, 1.0)
    th = work.thrust
    th[0], th[1], th[2], th[3], th[4], th[5] = t0, t1, t2, t3, t4, t5
    if not _advance(body, drag, axis_res, th, work, out, 0, k):
        return True, n_on
    done = _contact_check(body, geom, motion, work, out, seed, trials[0], 0, k + 1, True)
    true_readings(sense, geom, face_mod, face_bit, work.g, work, obs)
    return done, n_on


@njit(cache=True, inline="always")
def _env_load(work, b, X, V, Q, W, GW, GU, GI, GK):
    for j in range(3):
        work.x[j], work.v[j], work.w[j] = X[b, j], V[b, j], W[b, j]
        work.goal_w[j], work.goal_u[j] = GW[b, j], GU[b, j]
    for j in range(4):
        work.q[j] = Q[b, j]
    work.goal_i[0] = GI[b]
    work.goal_key[0] = GK[b]


@njit(cache=True, inline="always")
def _env_store(work, b, X, V, Q, W, GW, GU, GI, GK):
    for j in range(3):
        X[b, j], V[b, j], W[b, j] = work.x[j], work.v[j], work.w[j]
        GW[b, j], GU[b, j] = work.goal_w[j], work.goal_u[j]
    for j in range(4):
        Q[b, j] = work.q[j]
    GI[b] = work.goal_i[0]
    GK[b] = work.goal_key[0]


@njit(cache=True)
def env_batch_start(body, motion, geom, sense, work, out, seed, trials, q0, which, ks, counts, X, V, Q, W, GW, GU, GI,
                    GK, face_mod, face_bit, obs, dist, done):
    """Start the trials ``trials[b]`` of the batch rows ``which`` (vector environment)."""
    for i in range(which.shape[0]):
        b = which[i]
        _start_trial(motion, body, work, seed, trials, q0, b, out, True)
        done[b] = _contact_check(body, geom, motion, work, out, seed, trials[b], b, 0, True)
        true_readings(sense, geom, face_mod, face_bit, work.g, work, obs[b])
        dist[b] = goal_distance_far(geom, work.g)
        ks[b] = 0
        counts[b] = 0
        _env_store(work, b, X, V, Q, W, GW, GU, GI, GK)


@njit(cache=True, nogil=True, _nrt=False)
def env_batch_step(body, motion, drag, axis_res, geom, sense, work, out, seed, trials, active, ks, counts, X, V, Q, W,
                   GW, GU, GI, GK, per_face, actions, face_mod, face_bit, obs, dist, done):
    """One control period for every active row b: pumps ``actions[b]`` (F,), motion, the contact
    check of the next step, goal readings ``obs[b]`` and distance ``dist[b]``."""
    th = work.thrust
    for b in range(active.shape[0]):
        if not active[b]:
            continue
        _env_load(work, b, X, V, Q, W, GW, GU, GI, GK)
        t0 = t1 = t2 = t3 = t4 = t5 = 0.0
        for f in range(actions.shape[1]):
            if actions[b, f]:
                counts[b] += 1
                t0, t1, t2, t3, t4, t5 = _add_face(t0, t1, t2, t3, t4, t5, per_face, f, 1.0)
        th[0], th[1], th[2], th[3], th[4], th[5] = t0, t1, t2, t3, t4, t5
        rot_matrix(work.q, work.R)
        if _advance(body, drag, axis_res, th, work, out, b, ks[b]):
            done[b] = _contact_check(body, geom, motion, work, out, seed, trials[b], b, ks[b] + 1, True)
        else:
            done[b] = True
        ks[b] += 1
        true_readings(sense, geom, face_mod, face_bit, work.g, work, obs[b])
        dist[b] = goal_distance_far(geom, work.g)
        _env_store(work, b, X, V, Q, W, GW, GU, GI, GK)


@njit(cache=True, nogil=True, _nrt=False)
def table_policy_batch(line_table, pump_table, nf, lines0, surf_c, face_pos, face_bit, obs, idx, actions, lo, hi):
    """A Boolean controller's per-module policies and wired-OR lines for a batch: goal readings
    obs (B, F) of the actuated faces -> pump bits actions (B, F).  Only the S modules with an
    actuated face can read the goal: ``surf_c`` (S,) their contact bits, ``face_pos`` (F,) the
    module of each actuated face among them; ``lines0``: the constant OR of the other modules'
    lines.  idx (B, S) scratch.  Rows lo..hi-1 (callers split the rows between threads: the GIL
    is released); within a row, three passes without branches: inputs from the faces, lines
    from the modules, pumps to the faces."""
    S, F = surf_c.shape[0], face_pos.shape[0]
    for b in range(lo, hi):
        for i in range(S):
            idx[b, i] = surf_c[i]
        for f in range(F):
            idx[b, face_pos[f]] |= np.int16(obs[b, f]) << (nf + face_bit[f])
        lines = lines0
        for i in range(S):
            lines |= line_table[idx[b, i]]
        high = np.int64(lines) << (2 * nf)
        for f in range(F):
            actions[b, f] = (pump_table[idx[b, face_pos[f]] | high] >> face_bit[f]) & 1 == 1
