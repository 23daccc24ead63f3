"""Compiled trial loops (Numba) for box robots: the ``compiled`` path.

One call runs whole trials, step by step, with everything a trial needs as flat
arrays (built by :mod:`mhpsim.compiled`).  Each trial's arithmetic is independent of
the others, so results do not depend on how trials are split among calls or threads.
The plain NumPy per-module path (:mod:`mhpsim.trials` with ``path="reference"``)
stays the definition of correct behaviour; the tests hold this file to it.

What makes it fast, beyond being compiled:

* **Drag in closed form per side.**  On one side of a box (normal axis a, sign s)
  the faces sit on a regular grid (p_j, q_k), and the normal speed of a face is
  linear in its position: u.n = A + B q + C p.  The drag moments (sum over advancing
  faces of max(u.n, 0) times 1, r, r r^T; see :mod:`mhpsim.drag`) are sums of a
  linear function times low powers of p and q over the part of the grid where that
  linear function is positive.  Rows (fixed q) that are wholly positive are summed
  at once from prefix power sums of q; only rows that the zero line crosses are
  summed one by one, each from prefix power sums of p.  We orient rows so that at
  most n - 1 rows are crossed.  The face-by-face sum is never formed, so the cost
  per step is O(1) when the robot translates or turns about a body axis, and O(n)
  (n modules per edge) in the worst case, instead of O(n^2).
* **Boolean controllers without noise: one table.**  A box's modules fall into at
  most 27 contact classes and every module's goal readings follow from the 2N-bit
  "front" code (which side planes the goal is in front of), so lines, pumps, pump
  wrench and pump count are functions of that code: 2^(2N) precomputed rows.
* **Boolean controllers with noise: exact in distribution, grouped.**  Interior
  modules (no outer face) only act through the wired-OR lines; their lines' OR is
  drawn with one uniform from its exact distribution (the OR of n i.i.d. line
  vectors, computed by repeated squaring).  Each module with an outer face draws one
  uniform: below (1 - P/2)^(2N) its sensors read true; otherwise a second uniform
  picks its nonzero 2N-bit flip mask e by Walker's alias method, with probabilities
  proportional to (P/2)^|e| (1 - P/2)^(2N - |e|).  The pump wrench is the noise-free
  class sum for the drawn line state plus corrections for those modules.  Actuation noise is drawn per
  actuated face exactly as on the reference path (same stream, same element), so
  with actuation noise alone this path samples the very same trial as the reference.
* **Centralized: per-face allocation** with the same operation order as NumPy.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from mhpsim.engine.rng import ACTUATION, SENSOR_GROUPED

MODE_TABLE, MODE_NOISY, MODE_CENTRAL = 0, 1, 2

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_U30, _U27, _U31, _U11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0


# ---------------------------------------------------------------- random numbers
@njit(cache=True, inline="always")
def mix(z):
    """SplitMix64 output function of z + golden (as :func:`mhpsim.rng._mix`)."""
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
    """Element e of a stream (as :func:`mhpsim.rng.uniforms`)."""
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


# ---------------------------------------------------------------- drag
@njit(cache=True, inline="always")
def _positive_range(alpha, beta, x0, sp, n):
    """[lo, hi) of the k in 0..n-1 with alpha + beta * (x0 + sp k) > 0 (x sorted, step sp)."""
    if beta == 0.0:
        if alpha > 0.0:
            return 0, n
        return 0, 0
    t = (-alpha / beta - x0) / sp
    if beta > 0.0:
        if t >= n:
            lo = n
        elif t < 0.0:
            lo = 0
        else:
            lo = int(math.floor(t)) + 1
        while lo > 0 and alpha + beta * (x0 + sp * (lo - 1)) > 0.0:
            lo -= 1
        while lo < n and not (alpha + beta * (x0 + sp * lo) > 0.0):
            lo += 1
        return lo, n
    if t >= n:
        hi = n
    elif t < 0.0:
        hi = 0
    else:
        hi = int(math.ceil(t))
    while hi < n and alpha + beta * (x0 + sp * hi) > 0.0:
        hi += 1
    while hi > 0 and not (alpha + beta * (x0 + sp * (hi - 1)) > 0.0):
        hi -= 1
    return 0, hi


@njit(cache=True)
def box_drag(sides, pre, dcoef, v, w, out, buf):
    """Body-frame drag wrench (6,) into ``out`` for body-frame v, w (3,) (moment form).

    ``sides`` (nsides, 11): axis, sign, plane coordinate r_a, p axis, q axis, p0, q0,
    spacing, unused, n_p, n_q (as floats); ``pre`` (nsides, 2, 4, nmax + 1): prefix
    power sums of the p and q coordinates; ``buf`` (24,): scratch, so that the
    step loop allocates nothing.
    """
    m0 = 0.0
    m1 = buf[0:3]
    m2 = buf[3:9]         # xx, yy, zz, xy, xz, yz
    coef = buf[9:12]
    r1 = buf[12:15]
    sq = buf[15:24]       # 3 x 3, row-major
    m1[:] = 0.0
    m2[:] = 0.0
    for s in range(sides.shape[0]):
        a = int(sides[s, 0])
        sg = sides[s, 1]
        ra = sides[s, 2]
        pa = int(sides[s, 3])
        qa = int(sides[s, 4])
        sp = sides[s, 7]
        # u.n = sg * (v_a + w_a1 r_a2 - w_a2 r_a1), with (a1, a2) = (a+1, a+2) mod 3
        a1 = (a + 1) % 3
        a2 = (a + 2) % 3
        A = sg * v[a]
        coef[a1] = -sg * w[a2]
        coef[a2] = sg * w[a1]
        B = coef[qa]
        C = coef[pa]
        swap = abs(C) > abs(B)
        # rows run along the "row" axis (coordinate x, slope Cr); rows are indexed by y (slope Br)
        if swap:
            xi, yi = 1, 0
            Br, Cr = C, B
        else:
            xi, yi = 0, 1
            Br, Cr = B, C
        x0 = sides[s, 5 + xi]
        y0 = sides[s, 5 + yi]
        nx = int(sides[s, 9 + xi])
        ny = int(sides[s, 9 + yi])
        X = pre[s, xi]
        Y = pre[s, yi]
        xl = x0 + sp * (nx - 1)
        # rows wholly positive: both ends positive; any positive: either end
        lo1, hi1 = _positive_range(A + Cr * x0, Br, y0, sp, ny)
        lo2, hi2 = _positive_range(A + Cr * xl, Br, y0, sp, ny)
        flo, fhi = max(lo1, lo2), min(hi1, hi2)
        alo, ahi = min(lo1, lo2), max(hi1, hi2)
        if lo1 == hi1:
            alo, ahi = lo2, hi2
        elif lo2 == hi2:
            alo, ahi = lo1, hi1
        t00 = t10 = t01 = t20 = t02 = t11 = 0.0
        if fhi > flo:
            F0, F1, F2, F3 = X[0, nx], X[1, nx], X[2, nx], X[3, nx]
            Q0 = Y[0, fhi] - Y[0, flo]
            Q1 = Y[1, fhi] - Y[1, flo]
            Q2 = Y[2, fhi] - Y[2, flo]
            Q3 = Y[3, fhi] - Y[3, flo]
            t00 += A * F0 * Q0 + Br * F0 * Q1 + Cr * F1 * Q0
            t10 += A * F1 * Q0 + Br * F1 * Q1 + Cr * F2 * Q0
            t20 += A * F2 * Q0 + Br * F2 * Q1 + Cr * F3 * Q0
            t01 += A * F0 * Q1 + Br * F0 * Q2 + Cr * F1 * Q1
            t11 += A * F1 * Q1 + Br * F1 * Q2 + Cr * F2 * Q1
            t02 += A * F0 * Q2 + Br * F0 * Q3 + Cr * F1 * Q2
        if fhi > flo:       # crossed rows lie on either side of the wholly positive block
            r_a, r_b, r_c, r_d = alo, flo, fhi, ahi
        else:
            r_a, r_b, r_c, r_d = alo, ahi, ahi, ahi
        for part in range(2):
            k0, k1 = (r_a, r_b) if part == 0 else (r_c, r_d)
            for k in range(k0, k1):
                y = y0 + sp * k
                u0 = A + Br * y
                jlo, jhi = _positive_range(u0, Cr, x0, sp, nx)
                if jhi <= jlo:
                    continue
                P0 = X[0, jhi] - X[0, jlo]
                P1 = X[1, jhi] - X[1, jlo]
                P2 = X[2, jhi] - X[2, jlo]
                P3 = X[3, jhi] - X[3, jlo]
                r00 = u0 * P0 + Cr * P1
                r10 = u0 * P1 + Cr * P2
                r20 = u0 * P2 + Cr * P3
                t00 += r00
                t10 += r10
                t20 += r20
                t01 += y * r00
                t11 += y * r10
                t02 += y * y * r00
        if swap:        # back to (p, q): x was q, y was p
            t10, t01 = t01, t10
            t20, t02 = t02, t20
        # moments of this side: r = (r_a, p, q) on axes (a, pa, qa)
        m0 += t00
        r1[a] = ra * t00
        r1[pa] = t10
        r1[qa] = t01
        m1 += r1
        sq[3 * a + a] = ra * ra * t00
        sq[3 * pa + pa] = t20
        sq[3 * qa + qa] = t02
        sq[3 * a + pa] = sq[3 * pa + a] = ra * t10
        sq[3 * a + qa] = sq[3 * qa + a] = ra * t01
        sq[3 * pa + qa] = sq[3 * qa + pa] = t11
        m2[0] += sq[0]
        m2[1] += sq[4]
        m2[2] += sq[8]
        m2[3] += sq[1]
        m2[4] += sq[2]
        m2[5] += sq[5]
    s0 = dcoef * m0
    s1x, s1y, s1z = dcoef * m1[0], dcoef * m1[1], dcoef * m1[2]
    xx, yy, zz = dcoef * m2[0], dcoef * m2[1], dcoef * m2[2]
    xy, xz, yz = dcoef * m2[3], dcoef * m2[4], dcoef * m2[5]
    wx, wy, wz = w[0], w[1], w[2]
    trace = xx + yy + zz
    out[0] = s0 * v[0] + (wy * s1z - wz * s1y)
    out[1] = s0 * v[1] + (wz * s1x - wx * s1z)
    out[2] = s0 * v[2] + (wx * s1y - wy * s1x)
    out[3] = (s1y * v[2] - s1z * v[1]) + trace * wx - (xx * wx + xy * wy + xz * wz)
    out[4] = (s1z * v[0] - s1x * v[2]) + trace * wy - (xy * wx + yy * wy + yz * wz)
    out[5] = (s1x * v[1] - s1y * v[0]) + trace * wz - (xz * wx + yz * wy + zz * wz)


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


@njit(cache=True)
def integrate(dim, nsub, h, inv_m, I, Iinv, sides, pre, dcoef, thrust, x, v, q, w, R, scratch):
    """One control period with the pump wrench ``thrust`` fixed (as :func:`mhpsim.dynamics.step`)."""
    vb = scratch[0:3]
    dw = scratch[3:9]
    iw = scratch[9:12]
    dbuf = scratch[12:36]
    for i in range(nsub):
        if i > 0:
            rot_matrix(q, R)
        apply_t(R, v, vb)
        box_drag(sides, pre, dcoef, vb, w, dw, dbuf)
        f0, f1, f2 = thrust[0] + dw[0], thrust[1] + dw[1], thrust[2] + dw[2]
        t0, t1, t2 = thrust[3] + dw[3], thrust[4] + dw[4], thrust[5] + dw[5]
        if dim == 2:
            f2 = 0.0
            t0 = 0.0
            t1 = 0.0
        hm = h * inv_m
        nv0 = v[0] + hm * (R[0, 0] * f0 + R[0, 1] * f1 + R[0, 2] * f2)
        nv1 = v[1] + hm * (R[1, 0] * f0 + R[1, 1] * f1 + R[1, 2] * f2)
        nv2 = v[2] + hm * (R[2, 0] * f0 + R[2, 1] * f1 + R[2, 2] * f2)
        for j in range(3):
            iw[j] = w[0] * I[j, 0] + w[1] * I[j, 1] + w[2] * I[j, 2]
        g0 = t0 - (w[1] * iw[2] - w[2] * iw[1])
        g1 = t1 - (w[2] * iw[0] - w[0] * iw[2])
        g2 = t2 - (w[0] * iw[1] - w[1] * iw[0])
        nw0 = w[0] + h * (g0 * Iinv[0, 0] + g1 * Iinv[0, 1] + g2 * Iinv[0, 2])
        nw1 = w[1] + h * (g0 * Iinv[1, 0] + g1 * Iinv[1, 1] + g2 * Iinv[1, 2])
        nw2 = w[2] + h * (g0 * Iinv[2, 0] + g1 * Iinv[2, 1] + g2 * Iinv[2, 2])
        v[0], v[1], v[2] = nv0, nv1, nv2
        w[0], w[1], w[2] = nw0, nw1, nw2
        x[0] = x[0] + h * v[0]
        x[1] = x[1] + h * v[1]
        x[2] = x[2] + h * v[2]
        hh = 0.5 * h
        b1, b2, b3 = hh * w[0], hh * w[1], hh * w[2]
        pw, px, py, pz = q[0], q[1], q[2], q[3]
        qw = pw * 1.0 - px * b1 - py * b2 - pz * b3
        qx = pw * b1 + px * 1.0 + py * b3 - pz * b2
        qy = pw * b2 - px * b3 + py * 1.0 + pz * b1
        qz = pw * b3 + px * b2 - py * b1 + pz * 1.0
        nrm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        q[0], q[1], q[2], q[3] = qw / nrm, qx / nrm, qy / nrm, qz / nrm


# ---------------------------------------------------------------- control
@njit(cache=True, inline="always")
def _add_face(t0, t1, t2, t3, t4, t5, per_face, f, c):
    """(t0..t5) + c * per_face[f] (six scalars: kept out of memory in the callers' loops)."""
    return (t0 + c * per_face[f, 0], t1 + c * per_face[f, 1], t2 + c * per_face[f, 2],
            t3 + c * per_face[f, 3], t4 + c * per_face[f, 4], t5 + c * per_face[f, 5])


@njit(cache=True)
def noisy_control(key_s, key_a, front, nf, ps, pa, codes, ext_mask, nmod, surface_class, smod_class,
                  mod_bits, mod_faces, int_cdf, flip_cdf, alias_prob, alias_of, line_table, pump_table, face_mod,
                  face_num, per_face, wtab2, ctab2, noisy_list, noisy_idx, noisy_count, mod_mask, hit_list, hit_u, ctrue, thrust):
    """Pump wrench (into ``thrust``) of a noisy Boolean controller for one trial-step.

    Returns (number of active external pumps, line bit mask).

    The wrench is the noise-free class sum for the drawn line state (``wtab2``) plus
    corrections for the modules whose sensors were corrupted and the pumps whose state
    was replaced.  Scratch: ``noisy_list``/``noisy_idx`` (S,), ``noisy_count`` (K,)
    zeros, ``mod_mask`` (S,) filled with -1 (all restored on return), ``hit_list``/``hit_u``
    (F,), ``ctrue`` (K,).
    """
    nf2 = nf << 1
    n_surf = len(smod_class)
    lines = 0
    if len(int_cdf) > 1:
        lines = draw(int_cdf, uniform(key_s, n_surf))
    n_noisy = 0
    if ps > 0.0:
        p0 = flip_cdf[0]
        n_alias = len(alias_prob)
        for m in range(n_surf):           # branch-free: keep the modules whose sensors were hit
            noisy_list[n_noisy] = m
            n_noisy += uniform(key_s, m) >= p0
        for i in range(n_noisy):
            m = noisy_list[i]
            k = smod_class[m]
            # which nonzero flip mask: Walker's alias method on a second uniform
            x = uniform(key_s, n_surf + 1 + m) * n_alias
            j = int(x)
            alt = alias_of[j]
            e = (j if x - j < alias_prob[j] else alt) + 1
            idx = codes[k] | (((front & ext_mask[k]) ^ e) << nf)
            lines |= line_table[idx]
            noisy_idx[i] = idx
            noisy_count[k] += 1
    for k in range(len(codes)):
        if surface_class[k]:
            if noisy_count[k] < nmod[k]:
                lines |= line_table[codes[k] | ((front & ext_mask[k]) << nf)]
            noisy_count[k] = 0
    row = front | (lines << nf)
    for j in range(6):
        thrust[j] = wtab2[row, j]
    count = ctab2[row]
    high = lines << nf2
    for k in range(len(codes)):           # each class's noise-free pump mask under these lines
        ctrue[k] = pump_table[codes[k] | ((front & ext_mask[k]) << nf) | high]
    # corrections, without data-dependent branches (a zero correction adds zeros)
    t0 = t1 = t2 = t3 = t4 = t5 = 0.0
    for i in range(n_noisy):
        m = noisy_list[i]
        nm = pump_table[noisy_idx[i] | high]
        tm = ctrue[smod_class[m]]
        mod_mask[m] = nm
        for t in range(mod_faces.shape[1]):       # fixed width: padding slots have bit 7, always 0
            f = mod_faces[m, t]
            bit = mod_bits[m, t]
            c = ((nm >> bit) & 1) - ((tm >> bit) & 1)       # -1, 0 or +1
            count += c
            t0, t1, t2, t3, t4, t5 = _add_face(t0, t1, t2, t3, t4, t5, per_face, f, float(c))
    if pa > 0.0:
        half = 0.5 * pa
        n_hit = 0
        for f in range(len(face_mod)):    # branch-free: keep the pumps whose state is replaced
            u = uniform(key_a, f)
            hit_list[n_hit] = f
            hit_u[n_hit] = u
            n_hit += u < pa
        for i in range(n_hit):
            f = hit_list[i]
            m = face_mod[f]
            mm = mod_mask[m]
            mask = ctrue[smod_class[m]] if mm < 0 else mm
            c = (hit_u[i] >= half) - ((mask >> face_num[f]) & 1)
            count += c
            t0, t1, t2, t3, t4, t5 = _add_face(t0, t1, t2, t3, t4, t5, per_face, f, float(c))
    thrust[0] += t0
    thrust[1] += t1
    thrust[2] += t2
    thrust[3] += t3
    thrust[4] += t4
    thrust[5] += t5
    for i in range(n_noisy):
        mod_mask[noisy_list[i]] = -1
    return count, lines


@njit(cache=True)
def central_control(dim, g, prev, first, dt, Lam, tau_t, tau_r, Ap, Bp, per_face, key_a, pa, thrust):
    """Centralized pumps for one trial-step (as CentralizedController.act, then actuation
    noise as on the reference path); returns the count."""
    e0, e1, e2 = g[0], g[1], g[2]
    if dim == 2:
        e2 = 0.0
    nrm = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    dn = nrm if nrm > 0 else 1.0
    u0, u1, u2 = e0 / dn, e1 / dn, e2 / dn
    ax0 = 0.0 * u2 - 0.0 * u1
    ax1 = 0.0 * u0 - (-1.0) * u2
    ax2 = (-1.0) * u1 - 0.0 * u0
    s = math.sqrt(ax0 * ax0 + ax1 * ax1 + ax2 * ax2)
    c = u0 * -1.0 + u1 * 0.0 + u2 * 0.0
    ang = math.atan2(s, c)
    if s > 1e-12:
        ss = s if s > 1e-12 else 1.0
        n0, n1, n2 = ax0 / ss, ax1 / ss, ax2 / ss
    else:
        n0, n1, n2 = 0.0, 0.0, 1.0
    r0, r1, r2 = n0 * ang, n1 * ang, n2 * ang
    if dim == 2:
        r0 = 0.0
        r1 = 0.0
    if first:
        dt0 = dt1 = dt2 = dr0 = dr1 = dr2 = 0.0
    else:
        dt0, dt1, dt2 = (e0 - prev[0]) / dt, (e1 - prev[1]) / dt, (e2 - prev[2]) / dt
        dr0, dr1, dr2 = (r0 - prev[3]) / dt, (r1 - prev[4]) / dt, (r2 - prev[5]) / dt
    prev[0], prev[1], prev[2], prev[3], prev[4], prev[5] = e0, e1, e2, r0, r1, r2
    xt0, xt1, xt2 = e0 + tau_t * dt0, e1 + tau_t * dt1, e2 + tau_t * dt2
    xr0, xr1, xr2 = Lam * (r0 + tau_r * dr0), Lam * (r1 + tau_r * dr1), Lam * (r2 + tau_r * dr2)
    count = 0
    t0 = t1 = t2 = t3 = t4 = t5 = 0.0
    half = 0.5 * pa
    for f in range(Ap.shape[0]):          # without data-dependent branches (off pumps add zeros)
        cmd = (xt0 * Ap[f, 0] + xt1 * Ap[f, 1] + xt2 * Ap[f, 2]
               + xr0 * Bp[f, 0] + xr1 * Bp[f, 1] + xr2 * Bp[f, 2])
        on = 1 if cmd > 0 else 0
        if pa > 0.0:
            u = uniform(key_a, f)
            new = 1 if u >= half else 0
            on = new if u < pa else on
        count += on
        t0, t1, t2, t3, t4, t5 = _add_face(t0, t1, t2, t3, t4, t5, per_face, f, float(on))
    thrust[0], thrust[1], thrust[2], thrust[3], thrust[4], thrust[5] = t0, t1, t2, t3, t4, t5
    return count


# ---------------------------------------------------------------- trials
@njit(cache=True, nogil=True)
def run_trials(mode, dim, n_steps, nsub, dt, inv_m, I, Iinv, goal, goal_radius, lo, hi,
               sides, pre, dcoef,
               front_axis, front_sign, offset, wtab, ctab,
               seed, trials, ps, pa, codes, ext_mask, nmod, surface_class, smod_class, mod_bits, mod_faces,
               int_cdf, flip_cdf, alias_prob, alias_of, line_table, pump_table, face_mod, face_num, per_face, wtab2, ctab2,
               Lam, tau_t, tau_r, Ap, Bp,
               q0, done_step, reached, final_dist, pump_count, final_g, status):
    """Run trials ``trials`` from orientations q0 (B, 4) to contact or timeout.

    Writes per trial: done_step (step of contact or n_steps), reached, final_dist,
    pump_count (active external pumps summed over steps), final_g (body-frame goal at
    the end) and status (0 ok, 1 non-finite state).
    """
    nf = len(offset)
    h = dt / nsub
    R = np.zeros((3, 3))
    g = np.zeros(3)
    rel = np.zeros(3)
    thrust = np.zeros(6)
    scratch = np.zeros(36)
    prev = np.zeros(6)
    S = len(smod_class)
    noisy_list = np.zeros(S, dtype=np.int64)
    noisy_idx = np.zeros(S, dtype=np.int64)
    noisy_count = np.zeros(len(codes), dtype=np.int64)
    mod_mask = np.full(S, -1, dtype=np.int64)
    hit_list = np.zeros(len(face_mod), dtype=np.int64)
    hit_u = np.zeros(len(face_mod))
    ctrue = np.zeros(len(codes), dtype=np.int64)
    for b in range(len(trials)):
        x = np.zeros(3)
        v = np.zeros(3)
        w = np.zeros(3)
        q = q0[b].copy()
        count = 0
        status[b] = 0
        for k in range(n_steps + 1):
            rot_matrix(q, R)
            rel[0], rel[1], rel[2] = goal[0] - x[0], goal[1] - x[1], goal[2] - x[2]
            apply_t(R, rel, g)
            d0 = max(max(lo[0] - g[0], g[0] - hi[0]), 0.0)
            d1 = max(max(lo[1] - g[1], g[1] - hi[1]), 0.0)
            d2 = max(max(lo[2] - g[2], g[2] - hi[2]), 0.0)
            dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            hit = dist <= goal_radius
            if hit or k == n_steps:
                done_step[b] = k
                reached[b] = hit
                final_dist[b] = dist
                final_g[b, 0], final_g[b, 1], final_g[b, 2] = g[0], g[1], g[2]
                break
            if mode == MODE_CENTRAL:
                key_a = stream_key(seed, trials[b], k, ACTUATION)
                count += central_control(dim, g, prev, k == 0, dt, Lam, tau_t, tau_r, Ap, Bp, per_face, key_a, pa,
                                         thrust)
            else:
                front = 0
                for i in range(nf):
                    if g[front_axis[i]] * front_sign[i] > offset[i]:
                        front |= 1 << i
                if mode == MODE_TABLE:
                    for j in range(6):
                        thrust[j] = wtab[front, j]
                    count += ctab[front]
                else:
                    key_s = stream_key(seed, trials[b], k, SENSOR_GROUPED)
                    key_a = stream_key(seed, trials[b], k, ACTUATION)
                    count += noisy_control(key_s, key_a, front, nf, ps, pa, codes, ext_mask, nmod, surface_class,
                                           smod_class, mod_bits, mod_faces, int_cdf, flip_cdf, alias_prob,
                                           alias_of, line_table, pump_table, face_mod, face_num, per_face, wtab2, ctab2, noisy_list,
                                           noisy_idx, noisy_count, mod_mask, hit_list, hit_u, ctrue, thrust)[0]
            integrate(dim, nsub, h, inv_m, I, Iinv, sides, pre, dcoef, thrust, x, v, q, w, R, scratch)
            if not (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2])):
                status[b] = 1
                done_step[b] = k
                reached[b] = False
                final_dist[b] = np.nan
                break
        pump_count[b] = count


@njit(cache=True)
def sample_noisy(seed, step, trials, front, nf, ps, pa, codes, ext_mask, nmod, surface_class, smod_class,
                 mod_bits, mod_faces, int_cdf, flip_cdf, alias_prob, alias_of, line_table, pump_table, face_mod,
                 face_num, per_face, wtab2, ctab2, count_out, lines_out, thrust_out):
    """:func:`noisy_control` for many trials at one step and one front code (for tests)."""
    S = len(smod_class)
    noisy_list = np.zeros(S, dtype=np.int64)
    noisy_idx = np.zeros(S, dtype=np.int64)
    noisy_count = np.zeros(len(codes), dtype=np.int64)
    mod_mask = np.full(S, -1, dtype=np.int64)
    hit_list = np.zeros(len(face_mod), dtype=np.int64)
    hit_u = np.zeros(len(face_mod))
    ctrue = np.zeros(len(codes), dtype=np.int64)
    for b in range(len(trials)):
        key_s = stream_key(seed, trials[b], step, SENSOR_GROUPED)
        key_a = stream_key(seed, trials[b], step, ACTUATION)
        c, ln = noisy_control(key_s, key_a, front, nf, ps, pa, codes, ext_mask, nmod, surface_class, smod_class,
                              mod_bits, mod_faces, int_cdf, flip_cdf, alias_prob, alias_of, line_table,
                              pump_table, face_mod, face_num, per_face, wtab2, ctab2, noisy_list, noisy_idx,
                              noisy_count, mod_mask, hit_list, hit_u, ctrue, thrust_out[b])
        count_out[b] = c
        lines_out[b] = ln
