"""Engine kernels for Boolean controllers with per-module state or quorum lines (docs/controllers.md
"State and quorum lines").

One control step of such a controller, for every module m with readings (c, d) and state s:

1. drives: each line equation on (c, d, s) says whether m drives line k;
2. lines: line k reads on iff at least ``quorum[k]`` modules drive it (1: the wired OR);
3. pumps and next state: the pump and next-state equations on (c, d, s, lines); the state
   is replaced at the end of the step.

Each equation is a table over the bits it reads (:meth:`BooleanController.program`).
Modules of one contact class read the same (c, d) and start in the same state, so
without noise and occlusion they stay identical: the kernel evaluates one unit per class
and, beside them, only the modules *apart*: a module parts from its class at a step
where its readings differ (a blocked sight line, a noisy sensor) and rejoins when its
state equals its class's again (a vote's window has forgotten the odd reading). The
results are those of per-module evaluation.
When the pump equations read only contact bits and lines (3D-robust's), every module of
a class has its class's pumps, and the pump wrench is summed per class even after the
modules part.  Modules that can influence nothing are skipped (no actuated face, and no line
equation that can be true given their contact bits: the interior of a box under a
controller whose lines read ~c).  Each unit remembers the bits its line, pump and next-state equations last read and
reuses their outputs while those bits repeat; a next state that copies a bit (a vote's
shift register) is a bit move, not a table lookup.

Bit-sliced evaluation (``prog.by_words``, :func:`mhpsim.engine.plan.words_mode`: with sensor
noise, where most outer modules are apart at every step, and pumps per class): every module of
a live class in a *slot*, 64 a word; each contact, goal and state bit a row of words; the line
and next-state equations as sums of products on words, the drivers of a line a population
count; the sensor-noise draws of each slot put straight into the goal rows.  The same trials
as the class units, bit for bit (the pumps, and so the wrench sums, are the classes' either way).

Sensor and actuation noise use the Boolean kernel's laws and streams (over every module:
the interior modules' state can be changed by noise too; the bit-sliced evaluation reads
only the slots' elements, as the others can change nothing); the motion, contact and goal
steps are the Boolean kernel's.
"""
from __future__ import annotations

import numpy as np
from mhpsim.engine.jit import njit

from mhpsim.engine import cachestamp, kernels as _kernels
from mhpsim.engine.kernels import (BURST, HELD, _GOLDEN, _add_face, _advance, _burst_reset, _burst_sensors, _group_word,
                                   _contact_check, _record_step, _start_trial, _step_start,
                                   alias_masks, burst_pass, held_pump_sums, held_sensor_masks, kept_class_inputs, mix, nonzero_list,
                                   occlusion_exceptions, plane_ranks, pump_draws, replaced_pump, surface_sensor_noise)

# these kernels inline kernels.py's helpers: their cache must be rebuilt when that file changes
cachestamp.depend_on(__file__, _kernels.__file__)


@njit(cache=True, inline="always")
def _eval(prog, e, word):
    """Equation e on a module word (c | d << nf | s << 2nf | lines << 2nf + S)."""
    j = 0
    a = prog.sup_ptr[e]
    for t in range(a, prog.sup_ptr[e + 1]):
        j |= ((word >> prog.sup_pos[t]) & 1) << (t - a)
    return prog.tab[prog.tab_ptr[e] + j]


@njit(cache=True, inline="always")
def _drives(prog, w1, can):
    """Line drives; ``can``: the lines this unit's class can drive at all (the others are false)."""
    d = 0
    for ln in range(prog.n_lines):
        if (can >> ln) & 1:
            d |= np.int64(_eval(prog, ln, w1)) << ln
    return d


@njit(cache=True, inline="always")
def _pumps(prog, w2):
    M, S = prog.n_lines, prog.n_state
    r = 0
    for i in range(prog.nf):
        r |= np.int64(_eval(prog, M + S + i, w2)) << i
    return r


@njit(cache=True, inline="always")
def _next_by_equation(prog, w2):
    """The next-state bits given by equations (copies excluded)."""
    M = prog.n_lines
    r = 0
    for j in range(prog.n_state):
        if prog.copy_src[j] < 0:
            r |= np.int64(_eval(prog, M + j, w2)) << j
    return r


@njit(cache=True, inline="always")
def _next_state(prog, w2, by_equation):
    """The next state: the equations' bits, and every shift register moved on by one reading."""
    r = by_equation | (((w2 >> (2 * prog.nf)) << 1) & prog.reg_shift)    # every register moves on by one
    for g in range(prog.reg_start.shape[0]):
        r |= ((w2 >> prog.reg_src[g]) & 1) << prog.reg_start[g]            # and takes its new reading
    return r


@njit(cache=True, inline="always")
def _unit_drives(prog, w1, can, k1, drive, u):
    """Drives of unit u (memoised on the bits the line equations read)."""
    key = w1 & prog.drive_mask
    if key != k1[u]:
        k1[u] = key
        drive[u] = _drives(prog, w1, can)
    return drive[u]


@njit(cache=True, inline="always")
def _unit_step(prog, w2, kp, pm, ks, ns, u):
    """Pump mask of unit u; its next state into ns[u] (memoised on the bits the equations read)."""
    key = w2 & prog.pump_mask
    if key != kp[u]:
        kp[u] = key
        pm[u] = _pumps(prog, w2)
    key = w2 & prog.state_mask
    if key != ks[u]:
        ks[u] = key
        ns[u] = _next_by_equation(prog, w2)
    return pm[u], _next_state(prog, w2, ns[u])


_M1 = np.uint64(0x5555555555555555)
_M2 = np.uint64(0x3333333333333333)
_M4 = np.uint64(0x0F0F0F0F0F0F0F0F)
_H01 = np.uint64(0x0101010101010101)


@njit(cache=True, inline="always")
def _popcount(x):
    """Set bits of a 64-bit word (the SWAR count, which LLVM compiles to one instruction)."""
    v = np.uint64(x)
    v = v - ((v >> np.uint64(1)) & _M1)
    v = (v & _M2) + ((v >> np.uint64(2)) & _M2)
    v = (v + (v >> np.uint64(4))) & _M4
    return np.int64((v * _H01) >> np.uint64(56))


@njit(cache=True, inline="always")
def _word_bit(prog, sw, p, w, lines):
    """Word w of module-word bit p over the slots (bit-sliced evaluation): a contact, goal or state
    bit of 64 slots, or a line (the same in every slot)."""
    nf, S = prog.nf, prog.n_state
    if p < nf:
        return prog.slot_c[p, w]
    if p < 2 * nf:
        return sw.wd[p - nf, w]
    if p < 2 * nf + S:
        return sw.ws[p - 2 * nf, w]
    return -((lines >> (p - 2 * nf - S)) & 1)


@njit(cache=True, inline="always")
def _and_bit_row(prog, sw, p, neg, lines, term):
    """term[w] &= (word w of module-word bit p, :func:`_word_bit`) ^ neg for every word w: the row is
    chosen once, then one loop over the words (it vectorizes)."""
    nf, S = prog.nf, prog.n_state
    if p >= 2 * nf + S:                 # a line: the same in every slot
        v = -((lines >> (p - 2 * nf - S)) & 1) ^ neg
        for w in range(term.shape[0]):
            term[w] &= v
        return
    if p < nf:
        row = prog.slot_c[p]
    elif p < 2 * nf:
        row = sw.wd[p - nf]
    else:
        row = sw.ws[p - 2 * nf]
    for w in range(term.shape[0]):
        term[w] &= row[w] ^ neg


@njit(cache=True, inline="always")
def _words_eq(prog, sw, e, lines, out, term):
    """Equation e on every word of the slots into out (W,): the OR of its cover's products
    (complemented for a cover of its zeros), each product over all words at once (term (W,) scratch):
    a literal's row is chosen once, not once a word."""
    W = out.shape[0]
    for w in range(W):
        out[w] = 0
    for c in range(prog.cube_ptr[e], prog.cube_ptr[e + 1]):
        for w in range(W):
            term[w] = -1
        for t in range(prog.lit_ptr[c], prog.lit_ptr[c + 1]):
            _and_bit_row(prog, sw, prog.lit_pos[t], prog.lit_neg[t], lines, term)
        for w in range(W):
            out[w] |= term[w]
    inv = prog.eq_inv[e]
    for w in range(W):
        out[w] ^= inv


@njit(cache=True, inline="always")
def _range_words(row, a, b):
    """Set slots a .. b-1 of a row of words."""
    for w in range(a >> 6, ((b - 1) >> 6) + 1):
        lo = max(a - 64 * w, 0)
        hi = min(b - 64 * w, 64)
        high = np.int64(-1) if hi == 64 else (np.int64(1) << hi) - 1
        row[w] |= high & ~((np.int64(1) << lo) - 1)


@njit(cache=True, inline="always")
def _word_inputs(prog, sense, work, sw, cls_idx, code, n_exc):
    """The slots' goal bits this step: their classes' (rebuilt when the rank code changes), then each
    exception's own."""
    nf, W = prog.nf, sw.wd.shape[1]
    if sw.wmemo[0] != code:
        sw.wmemo[0] = code
        for i in range(nf):
            for w in range(W):
                sw.wdb[i, w] = 0
        for k in range(cls_idx.shape[0]):
            a, b = prog.cls_slot_ptr[k], prog.cls_slot_ptr[k + 1]
            if a < b:
                dk = cls_idx[k] >> nf
                for i in range(nf):
                    if (dk >> i) & 1:
                        _range_words(sw.wdb[i], a, b)
    for i in range(nf):
        for w in range(W):
            sw.wd[i, w] = sw.wdb[i, w]
    for t in range(n_exc):
        m = work.exc_list[t]
        sl = prog.slot_of[m]
        if sl >= 0:
            w = sl >> 6
            bit = np.int64(1) << (sl & 63)
            v = work.mod_idx[m] >> nf
            for i in range(nf):
                sw.wd[i, w] = (sw.wd[i, w] & ~bit) | (-((v >> i) & 1) & bit)


@njit(cache=True, inline="always")
def _slot_bits(vals, i, w, n):
    """Bit i of the values of slots 64 w .. 64 w + 63 (below n) as a word."""
    r = np.int64(0)
    a = 64 * w
    for b in range(min(64, n - a)):
        r |= ((vals[a + b] >> i) & 1) << b
    return r


@njit(cache=True, inline="always")
def _word_noise(prog, noise, work, sw, key_s):
    """Sensor noise (replace, flip, held) on the slots' goal bits: the draws of
    :func:`~mhpsim.engine.kernels.surface_sensor_noise` (each module's mask from its place in the stream;
    :func:`~mhpsim.engine.kernels.sensor_masks`' law), without a branch and without an exception list,
    and only for the slots (the other modules' draws could change nothing).  Held: the trial's draws
    (:func:`~mhpsim.engine.kernels.held_sensor_masks`), as the slots' words of faulty sensors and of
    their values in ``sw.wh`` (rows i and nf + i: goal bit i), built at the trial's first step and
    kept while the key stays the same (``sw.wmemo[1]`` = 1, ``wmemo[2]`` the key): the same words as
    building them again."""
    nf, W = prog.nf, sw.wd.shape[1]
    n = prog.slot_noise.shape[0]
    if noise.model == HELD:
        if sw.wmemo[1] != 1 or sw.wmemo[2] != np.int64(key_s):
            masks = held_sensor_masks(noise, work, key_s)
            for s in range(n):
                m = masks[prog.slot_noise[s]]
                sw.wm[s] = m & 0xFFFFFFFF
                sw.wv[s] = m >> 32
            for i in range(nf):
                for w in range(W):
                    sw.wh[i, w] = _slot_bits(sw.wm, i, w, n)
                    sw.wh[nf + i, w] = _slot_bits(sw.wv, i, w, n)
            sw.wmemo[1], sw.wmemo[2] = 1, np.int64(key_s)
        for i in range(nf):
            for w in range(W):
                sw.wd[i, w] = (sw.wd[i, w] & ~sw.wh[i, w]) | sw.wh[nf + i, w]
        return
    for s in range(n):                  # the slots' elements of the stream (those of the other modules: unread)
        sw.wm[s] = np.int64(mix(key_s + np.uint64(prog.slot_noise[s]) * _GOLDEN))
    alias_masks(noise.alias_word, noise.alias_bits, sw.wm, sw.wv, n)     # (wv: scratch)
    for i in range(nf):
        for w in range(W):
            sw.wd[i, w] ^= _slot_bits(sw.wm, i, w, n)


@njit(cache=True, inline="always")
def _word_drivers(prog, sw):
    """drivers[ln]: the slots whose line equation ln is true."""
    out, term = sw.wt[0], sw.wt[1]
    for ln in range(prog.n_lines):
        _words_eq(prog, sw, ln, 0, out, term)
        n = 0
        for w in range(out.shape[0]):
            n += _popcount(out[w] & prog.slot_valid[w])
        sw.drivers[ln] = n


@njit(cache=True, inline="always")
def _word_next(prog, sw, lines):
    """Every slot's next state (copies as bit moves, equations by their covers), then replace the state."""
    W, S, M = sw.wd.shape[1], prog.n_state, prog.n_lines
    for j in range(S):
        src = prog.copy_src[j]
        if src >= 0:
            for w in range(W):
                sw.ws2[j, w] = _word_bit(prog, sw, src, w, lines)
        else:
            _words_eq(prog, sw, M + j, lines, sw.ws2[j], sw.wt[1])
    for j in range(S):
        for w in range(W):
            sw.ws[j, w] = sw.ws2[j, w]


@njit(cache=True, inline="always")
def _face_on(prog, sense, sw, f):
    """Face f's pump as commanded this step (its module's own pumps if apart, else its class's)."""
    m = prog.face_mod[f]
    pm = sw.pm[m] if sw.isdiv[m] and not prog.pumps_by_class else sw.cpm[sense.mod_class[m]]
    return (pm >> prog.face_bit[f]) & 1


@njit(cache=True, internal=True)
def state_reset(prog, sw):
    """The start of a trial: every class in the initial state, no module apart, nothing remembered."""
    for k in range(sw.cst.shape[0]):
        sw.cst[k] = prog.init
        sw.ck1[k] = -1
        sw.ckp[k] = -1
        sw.cks[k] = -1
        sw.ndiv[k] = 0
    for i in range(sw.nd[0]):
        sw.isdiv[sw.div[i]] = False
    sw.nd[0] = 0
    sw.cmemo[0] = 0
    for j in range(sw.ws.shape[0]):                 # bit-sliced: every slot in the initial state
        v = -((prog.init >> j) & 1)
        for w in range(sw.ws.shape[1]):
            sw.ws[j, w] = v
    sw.wmemo[0] = -1
    sw.wmemo[1] = 0                                 # the held model's words: not built for this trial


@njit(cache=True, inline="always")
def _part(prog, sense, sw, m):
    """Module m leaves its class unit: it takes the class's state and keeps its own from now on."""
    if not sw.isdiv[m]:
        k = sense.mod_class[m]
        sw.isdiv[m] = True
        sw.div[sw.nd[0]] = m
        sw.nd[0] += 1
        sw.ndiv[k] += 1
        sw.st[m] = sw.cst[k]
        sw.k1[m] = -1
        sw.kp[m] = -1
        sw.ks[m] = -1


@njit(cache=True, _nrt=False, internal=True)
def stateful_control(sense, geom, prog, noise, g, key_s, key_a, work, sw, thrust, recording, rec_pumps, rec_d):
    """:func:`_stateful_control` compiled on its own, for the probes (:func:`stateful_at`); the trial
    kernel inlines it (a call passes every array of these structures by value: about 260 ns a step on
    the 10^3 box, more than the noise-free step itself)."""
    return _stateful_control(sense, geom, prog, noise, g, key_s, key_a, work, sw, thrust, recording, rec_pumps, rec_d,
                             False)


@njit(cache=True, _nrt=False, inline="always")
def _stateful_control(sense, geom, prog, noise, g, key_s, key_a, work, sw, thrust, recording, rec_pumps, rec_d,
                      words_ok):
    """Pump wrench (into ``thrust``) of one trial-step; returns (active pumps, line mask).

    Every class is one unit (its state ``sw.cst``) standing for its modules, except the modules
    *apart* (``sw.div``): a module parts when its readings differ from its class's (an exception:
    a blocked sight line, a noisy sensor) and rejoins when, after a step with its class's readings,
    its state equals the class's again, both over the bits that can matter for its class (``rel_in``,
    ``rel_state``: a face-3 module of 3D-robust parts only when its face-3 sensor differs).  Modules
    of classes that can influence nothing never part."""
    nf, S, M = prog.nf, prog.n_state, prog.n_lines
    sh_s, sh_l = 2 * nf, 2 * nf + S
    code = plane_ranks(sense, g, work.ranks)
    cls_idx = work.cls_idx
    if work.memo[0] != code:            # the class inputs are a function of the rank code
        kept_class_inputs(sense, work, code)
        work.memo[0] = code
    n_exc = occlusion_exceptions(sense, geom, g, cls_idx, work, 0, code)
    # words_ok: a constant of the caller (False: the probes, which never run bit-sliced; Numba then
    # drops that code before typing, and compiles less)
    words = False
    if words_ok:
        words = prog.by_words
    word_noise = words and noise.ps > 0.0 and noise.model != BURST
    if noise.ps > 0.0 and not word_noise:
        if noise.model == BURST:
            n_exc = _burst_sensors(noise, sense, work, key_s, cls_idx, n_exc)
        else:
            n_exc = surface_sensor_noise(noise, sense, work, key_s, cls_idx, n_exc)
    K = cls_idx.shape[0]
    if words_ok and words:                          # every live module bit-sliced: no unit apart
        _word_inputs(prog, sense, work, sw, cls_idx, code, n_exc)
        if word_noise:
            _word_noise(prog, noise, work, sw, key_s)
        _word_drivers(prog, sw)
    else:
        for i in range(n_exc):
            m = work.exc_list[i]
            k = sense.mod_class[m]
            if prog.cls_live[k] and (work.mod_idx[m] ^ cls_idx[k]) & prog.rel_in[k]:
                _part(prog, sense, sw, m)
        for ln in range(M):
            sw.drivers[ln] = 0
        for k in range(K):
            d = _unit_drives(prog, cls_idx[k] | (sw.cst[k] << sh_s), prog.cls_lines[k], sw.ck1, sw.cdrive, k)
            if d:
                n = prog.cls_count[k] - sw.ndiv[k]
                for ln in range(M):
                    sw.drivers[ln] += n * ((d >> ln) & 1)
        for i in range(sw.nd[0]):
            m = sw.div[i]
            kc = sense.mod_class[m]
            mi = work.mod_idx[m]
            idx = mi if mi >= 0 else cls_idx[kc]
            d = _unit_drives(prog, idx | (sw.st[m] << sh_s), prog.cls_lines[kc], sw.k1, sw.drive, m)
            if d:
                for ln in range(M):
                    sw.drivers[ln] += (d >> ln) & 1
    nd = sw.nd[0]
    lines = 0
    for ln in range(M):
        if sw.drivers[ln] >= prog.quorum[ln]:
            lines |= 1 << ln
    high = np.int64(lines) << sh_l
    cm, cs = sw.cmemo, sw.csum
    if cm[0] == 1 and cm[1] == code and cm[2] == lines:
        # every class unit reads what it read last step (cls_idx is a function of the rank code) in
        # the state it had then, which that step left unchanged: the same pumps and next states
        count = cm[3]
        t0, t1, t2, t3, t4, t5 = cs[0], cs[1], cs[2], cs[3], cs[4], cs[5]
    else:
        count = 0
        t0 = t1 = t2 = t3 = t4 = t5 = 0.0
        still = True
        for k in range(K):                          # every class, as if none of its modules were apart
            pm, nxt = _unit_step(prog, cls_idx[k] | (sw.cst[k] << sh_s) | high, sw.ckp, sw.cpm, sw.cks, sw.cns, k)
            if nxt != sw.cst[k]:
                still = False
            sw.cst[k] = nxt
            for i in range(nf):
                if (pm >> i) & 1:
                    count += prog.cls_nface[k, i]
                    t0 += prog.cls_wrench[k, i, 0]
                    t1 += prog.cls_wrench[k, i, 1]
                    t2 += prog.cls_wrench[k, i, 2]
                    t3 += prog.cls_wrench[k, i, 3]
                    t4 += prog.cls_wrench[k, i, 4]
                    t5 += prog.cls_wrench[k, i, 5]
        cm[0], cm[1], cm[2], cm[3] = (1 if still else 0), code, lines, count
        cs[0], cs[1], cs[2], cs[3], cs[4], cs[5] = t0, t1, t2, t3, t4, t5
    if words_ok and words:
        _word_next(prog, sw, lines)
    for i in range(nd):                             # the modules apart: own state, own pumps (a correction)
        m = sw.div[i]
        kc = sense.mod_class[m]
        mi = work.mod_idx[m]
        w2 = (mi if mi >= 0 else cls_idx[kc]) | (sw.st[m] << sh_s) | high
        if prog.pumps_by_class:
            key = w2 & prog.state_mask
            if key != sw.ks[m]:
                sw.ks[m] = key
                sw.ns[m] = _next_by_equation(prog, w2)
            sw.st[m] = _next_state(prog, w2, sw.ns[m])
        else:
            pm, nxt = _unit_step(prog, w2, sw.kp, sw.pm, sw.ks, sw.ns, m)
            sw.st[m] = nxt
            tm = sw.cpm[kc]
            if pm != tm:
                for t in range(prog.mod_face_ptr[m], prog.mod_face_ptr[m + 1]):
                    f = prog.mod_faces[t]
                    c = ((pm >> prog.face_bit[f]) & 1) - ((tm >> prog.face_bit[f]) & 1)
                    if c != 0:
                        count += c
                        t0, t1, t2, t3, t4, t5 = _add_face(t0, t1, t2, t3, t4, t5, prog.per_face, f, float(c))
    pa = noise.pa
    F = prog.face_mod.shape[0]
    burst = noise.model == BURST
    # per face: its burst (0, or 1 + the state held) or its draw; and the list of the faces they change
    act, chg = (work.hit_list, work.act_draw) if burst else (work.act_draw, work.hit_list)
    if pa > 0.0:                                        # the pumps actuation noise changes, in face order
        if burst:
            burst_pass(noise, work, key_a, F, act)
        else:
            pump_draws(noise, work, key_a, F, act)      # one vector loop (held: once per trial)
    if pa > 0.0 and prog.exact_sums and prog.face_grp.shape[0] == F and (prog.pumps_by_class or nd == 0):
        # every face commands its class's pump and the pump wrenches are integers (plan.exact_face_units):
        # the changes summed in integers, one vector loop (exactly the float sums in face order below)
        dn, s0, s1, s2, s3, s4, s5 = held_pump_sums(noise, work, prog.face_int, prog.face_grp, act, F,
                                                     _group_word(prog, sw.cpm))
        count += dn
        u = prog.face_unit
        t0, t1, t2 = t0 + float(s0) * u[0], t1 + float(s1) * u[1], t2 + float(s2) * u[2]
        t3, t4, t5 = t3 + float(s3) * u[3], t4 + float(s4) * u[4], t5 + float(s5) * u[5]
    elif pa > 0.0:
        dc = sw.fdelta
        n = 0
        for h in range(nonzero_list(act, F, chg)):     # the changes listed without a branch (coin flips)
            f = chg[h]
            cur = _face_on(prog, sense, sw, f)
            c = ((act[f] - 1) if burst else replaced_pump(noise, act[f], cur)) - cur
            chg[n] = f
            dc[n] = c
            n += c != 0
        for h in range(n):
            c = dc[h]
            count += c
            t0, t1, t2, t3, t4, t5 = _add_face(t0, t1, t2, t3, t4, t5, prog.per_face, chg[h], float(c))
    if recording:
        for f in range(F):
            m = prog.face_mod[f]
            on = cur = _face_on(prog, sense, sw, f)
            if pa > 0.0:
                a = act[f]
                if burst:
                    on = a - 1 if a > 0 else cur
                else:
                    on = replaced_pump(noise, a, cur)
            rec_pumps[f] = on == 1
            if words_ok and words:                      # the readings are in the slots' words
                sl = prog.slot_of[m]
                rec_d[f] = (sw.wd[prog.face_bit[f], sl >> 6] >> (sl & 63)) & 1 == 1
            else:
                mi = work.mod_idx[m]
                idx = mi if mi >= 0 else cls_idx[sense.mod_class[m]]
                rec_d[f] = (idx >> (nf + prog.face_bit[f])) & 1 == 1
    thrust[0], thrust[1], thrust[2], thrust[3], thrust[4], thrust[5] = t0, t1, t2, t3, t4, t5
    for i in range(n_exc):
        m = work.exc_list[i]
        work.mod_idx[m] = -1
        work.exc_count[sense.mod_class[m]] = 0
    i = 0                                           # rejoin: a module whose state is its class's again
    while i < sw.nd[0]:
        m = sw.div[i]
        kc = sense.mod_class[m]
        if (sw.st[m] ^ sw.cst[kc]) & prog.rel_state[kc] == 0:
            sw.isdiv[m] = False
            sw.ndiv[kc] -= 1
            sw.nd[0] -= 1
            sw.div[i] = sw.div[sw.nd[0]]
            continue
        i += 1
    return count, lines


@njit(cache=True, nogil=True, _nrt=False)
def run_stateful(body, motion, drag, axis_res, geom, sense, prog, noise, work, sw, seed, trials, q0, out, rec):
    """Run trials of a controller with state or quorum lines (as :func:`kernels.run_boolean`;
    ``sw``: the per-unit state and memo, :func:`mhpsim.engine.plan.new_state_work`)."""
    for b in range(trials.shape[0]):
        _start_trial(motion, body, work, seed, trials, q0, b, out, True)
        if noise.model == BURST:
            _burst_reset(work)
        state_reset(prog, sw)
        count = 0
        for k in range(body.n_steps + 1):
            if _contact_check(body, geom, motion, work, out, seed, trials[b], b, k, True):
                break
            recording, key_s, key_a = _step_start(noise, work, rec, seed, trials[b], k)
            faces = recording and rec.pumps.shape[2] > 0    # not a recording of poses only
            n_on, lines = _stateful_control(sense, geom, prog, noise, work.g, key_s, key_a, work, sw, work.thrust,
                                            faces, work.rec_pumps, work.rec_d, True)
            if recording:
                _record_step(rec, work, b, k, lines)
            count += n_on
            if not _advance(body, drag, axis_res, work.thrust, work, out, b, k):
                break
        out.pump_count[b] = count


@njit(cache=True)
def stateful_at(sense, geom, prog, noise, work, sw, goals, max_steps, wrench_out, count_out, lines_out, pumps_out,
                d_out, settle_out, recording):
    """Noise-free steady control at fixed body-frame goals (B, 3): from the initial state, repeat the
    step with the goal held until no unit's state changes (``settle_out[b]``: the steps that took,
    -1 if it did not settle within ``max_steps``); the outputs are those of the settled step.
    ``recording``: True, passed from Python (a run-time bool: a literal True would be a type of its
    own, so :func:`stateful_control` would be compiled a second time for it)."""
    thrust = work.thrust
    key = np.uint64(0)
    for b in range(goals.shape[0]):
        state_reset(prog, sw)
        settle_out[b] = -1
        for it in range(max_steps):
            prev_c = sw.cst.copy()
            prev_m = sw.st.copy()
            prev_n = sw.nd[0]
            n_on, lines = stateful_control(sense, geom, prog, noise, goals[b], key, key, work, sw, thrust, recording,
                                           work.rec_pumps, work.rec_d)
            same = prev_n == sw.nd[0]
            for k in range(prev_c.shape[0]):
                if prev_c[k] != sw.cst[k]:
                    same = False
            for i in range(sw.nd[0]):
                if prev_m[sw.div[i]] != sw.st[sw.div[i]]:
                    same = False
            if same:
                settle_out[b] = it
                break
        for j in range(6):
            wrench_out[b, j] = thrust[j]
        count_out[b] = n_on
        lines_out[b] = lines
        for f in range(work.rec_pumps.shape[0]):
            pumps_out[b, f] = work.rec_pumps[f]
            d_out[b, f] = work.rec_d[f]
