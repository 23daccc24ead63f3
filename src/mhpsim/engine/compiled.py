"""The ``compiled`` path: tables for :mod:`mhpsim.kernels` and the call that runs them.

Applies to box robots with a Boolean or the centralized controller, without contact
noise and without quasi-static motion.  Randomness:

* initial orientations: the same as every other path (stream INIT);
* actuation noise: the same stream and element (actuated face index) as the
  reference path, so with actuation noise alone the compiled path samples the very
  same trials;
* sensor noise: its own stream (:data:`mhpsim.rng.SENSOR_GROUPED`), one uniform per module with
  an outer face (its flip mask) plus one for the interior modules' lines.  The trials
  are then different samples of the same distribution as the reference path's (the
  tests compare the two statistically).

Threads: trials are split among ``threads`` Python threads (the kernel releases the
GIL).  Every trial's arithmetic is its own, so results do not depend on the split.
"""
from __future__ import annotations

import functools
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from mhpsim.model.robot import FACE_AXIS, FACE_SIGN, RHO, Robot

_MAX_THREADS_ENV = "MHPSIM_THREADS"


@functools.lru_cache(maxsize=None)
def available() -> tuple[bool, str]:
    """(True, "") if Numba imports, else (False, why)."""
    try:
        import numba  # noqa: F401
    except Exception as e:          # pragma: no cover - numba is a declared dependency
        return False, f"numba is not importable ({e})"
    return True, ""


def applies(robot: Robot, controller, params) -> bool:
    return (robot.is_box and controller.kind in ("boolean", "centralized")
            and not params.contact_noise and not params.quasi_static)


def default_threads() -> int:
    env = os.environ.get(_MAX_THREADS_ENV)
    if env:
        try:
            n = int(env)
        except ValueError:
            n = 0
        if n >= 1:
            return n
    return max(1, os.cpu_count() or 1)


# ---------------------------------------------------------------- drag tables
def drag_tables(robot: Robot):
    """(sides (6, 11), pre (6, 2, 4, nmax + 1)) for :func:`mhpsim.kernels.box_drag`."""
    cache = robot.__dict__.get("_compiled_drag")
    if cache is not None:
        return cache
    if not robot.is_box:
        raise ValueError("closed-form drag needs a box robot")
    s = robot.module_size
    rows, coords = [], []
    for face in range(6):
        sel = robot.ext_face == face
        r = robot.ext_centre[sel]
        a = int(FACE_AXIS[face])
        pa, qa = (a + 1) % 3, (a + 2) % 3
        axes = []
        for ax in (pa, qa):
            c = r[:, ax]
            idx = np.rint((c - c.min()) / s).astype(np.int64)
            n = int(idx.max()) + 1
            vals = np.empty(n)
            vals[idx] = c
            axes.append((idx, vals))
        (ip, pv), (iq, qv) = axes
        occ = np.zeros((len(pv), len(qv)), dtype=np.int64)
        np.add.at(occ, (ip, iq), 1)
        if not np.all(occ == 1):
            raise ValueError(f"side {face + 1} of robot {robot.name} is not a full grid")
        rows.append([a, float(FACE_SIGN[face]), float(r[0, a]), pa, qa, pv[0], qv[0], s, 0.0, len(pv), len(qv)])
        coords.append((pv, qv))
    nmax = max(max(len(pv), len(qv)) for pv, qv in coords)
    pre = np.zeros((6, 2, 4, nmax + 1))
    for i, (pv, qv) in enumerate(coords):
        for j, vals in enumerate((pv, qv)):
            for m in range(4):
                pre[i, j, m, 1:len(vals) + 1] = np.cumsum(vals**m)
                pre[i, j, m, len(vals) + 1:] = pre[i, j, m, len(vals)]
    cache = (np.array(rows, dtype=float), pre)
    robot.__dict__["_compiled_drag"] = cache
    return cache


def drag_wrench(robot: Robot, drag: float, v: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """(B, 6) drag wrench by the compiled closed form (for tests and comparisons)."""
    from mhpsim.engine import kernels
    sides, pre = drag_tables(robot)
    dcoef = -0.5 * RHO * drag * robot.face_area
    v, omega = np.atleast_2d(np.asarray(v, float)), np.atleast_2d(np.asarray(omega, float))
    out = np.zeros((len(v), 6))
    buf = np.zeros(24)
    for b in range(len(v)):
        kernels.box_drag(sides, pre, dcoef, np.ascontiguousarray(v[b]), np.ascontiguousarray(omega[b]), out[b], buf)
    return out


# ---------------------------------------------------------------- noise tables
def flip_probs(nf: int, p: float) -> np.ndarray:
    """(2^nf,) probability of each sensor flip mask when each bit is replaced w.p. p (flips w.p. p/2)."""
    f = 0.5 * p
    weight = np.array([bin(m).count("1") for m in range(1 << nf)])
    return f**weight * (1 - f) ** (nf - weight)


def flip_cdf(nf: int, p: float) -> np.ndarray:
    """CDF over the 2^nf sensor flip masks (see :func:`flip_probs`)."""
    return _cdf(flip_probs(nf, p))


def alias_table(prob: np.ndarray):
    """Walker/Vose alias table (threshold (n,), alias (n,)) for a distribution over 0..n-1."""
    prob = np.asarray(prob, float)
    n = len(prob)
    if not prob.sum() > 0:              # underflow (P ~ 1e-300): any valid table; never consulted
        prob = np.ones(n)
    scaled = prob * (n / prob.sum())
    thr, alias = np.ones(n), np.arange(n, dtype=np.int64)
    small = [i for i in range(n) if scaled[i] < 1.0]
    large = [i for i in range(n) if scaled[i] >= 1.0]
    while small and large:
        s_, l_ = small.pop(), large.pop()
        thr[s_], alias[s_] = scaled[s_], l_
        scaled[l_] -= 1.0 - scaled[s_]
        (small if scaled[l_] < 1.0 else large).append(l_)
    return thr, alias


def _cdf(prob: np.ndarray) -> np.ndarray:
    c = np.cumsum(prob)
    c = c / c[-1]
    c[-1] = 1.0
    return c


def or_power(q: np.ndarray, n: int) -> np.ndarray:
    """Distribution of the OR of n i.i.d. bit masks with distribution q (2^M,), by squaring."""
    size = len(q)
    result = np.zeros(size)
    result[0] = 1.0
    base = q.astype(float)
    while n:
        if n & 1:
            result = _or_combine(result, base)
        n >>= 1
        if n:
            base = _or_combine(base, base)
    return result


# ---------------------------------------------------------------- setup
class CompiledPlan:
    """Everything the kernel needs for one (robot, controller, params), as arrays."""

    def __init__(self, setup):
        self.setup = setup
        self._build(setup)
        self.inertia = setup.robot.inertia
        self.inertia_inv = setup.robot.inertia_inv
        # every array as a writable C-contiguous copy: one Numba signature serves all plans
        for k, v in list(vars(self).items()):
            if isinstance(v, np.ndarray):
                setattr(self, k, np.array(v, order="C", copy=True))

    def _build(self, setup):
        from mhpsim.engine import kernels
        robot, ctl, params = setup.robot, setup.controller, setup.params
        nf = robot.n_faces
        self.sides, self.pre = drag_tables(robot)
        self.dcoef = -0.5 * RHO * params.drag * robot.face_area
        lo, hi = robot.bbox_body
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        self.per_face = np.ascontiguousarray(setup.per_face)
        F = len(self.per_face)
        z1, zi = np.zeros(1), np.zeros(1, dtype=np.int64)
        self.front_axis = FACE_AXIS[:nf].astype(np.int64)
        self.front_sign = FACE_SIGN[:nf].astype(float)
        self.offset, self.wtab, self.ctab = z1, np.zeros((1, 6)), zi
        self.codes = self.ext_mask = self.smod_class = self.face_mod = self.face_num = zi
        self.nmod = self.surface_class = zi
        self.mod_bits = self.mod_faces = np.zeros((1, 1), dtype=np.int64)
        self.wtab2, self.ctab2 = np.zeros((1, 6)), zi
        self.int_cdf, self.flip = np.zeros(0), z1
        self.alias_prob, self.alias_of = z1, zi
        self.line_table = self.pump_table = np.zeros(1, dtype=np.uint8)
        self.Lam = self.tau_t = self.tau_r = 0.0
        self.Ap = self.Bp = np.zeros((0, 3))
        self.ps, self.pa = float(params.sensor_noise), float(params.actuation_noise)
        if ctl.kind == "centralized":
            self.mode = kernels.MODE_CENTRAL
            Ap, Bp = ctl.allocation(robot)
            self.Ap, self.Bp = np.ascontiguousarray(Ap), np.ascontiguousarray(Bp)
            gk = ctl.gains
            L = float(robot.extent.max() * robot.module_size)
            self.Lam, self.tau_t, self.tau_r = L * gk["lam"], float(gk["tau_t"]), float(gk["tau_r"])
            self.offset = np.zeros(nf)
            return
        from mhpsim.engine.fastpath import BoxClasses
        cl = setup.classes if setup.classes is not None else BoxClasses.build(robot, setup.per_face)
        self.offset = np.asarray(cl.offset, float)
        if self.ps == 0 and self.pa == 0:
            self.mode = kernels.MODE_TABLE
            fronts = np.arange(1 << nf, dtype=np.int64)
            masks, _ = cl.masks(ctl, fronts)
            w, n = cl.wrench_and_count(masks)
            self.wtab, self.ctab = np.ascontiguousarray(w), n.astype(np.int64)
            return
        self.mode = kernels.MODE_NOISY
        self.codes = cl.codes.astype(np.int64)
        self.ext_mask = cl.ext_mask.astype(np.int64)
        self.line_table = np.ascontiguousarray(ctl.line_table, dtype=np.uint8) if ctl.num_lines else \
            np.zeros(1 << (2 * nf), dtype=np.uint8)
        self.pump_table = np.ascontiguousarray(ctl.pump_table, dtype=np.uint8)
        act = robot.ext_active
        fmod, fnum = robot.ext_module[act], robot.ext_face[act]
        surface = np.unique(fmod)
        where = np.full(robot.n_modules, -1, dtype=np.int64)
        where[surface] = np.arange(len(surface))
        self.smod_class = cl.of_module[surface].astype(np.int64)
        self.face_mod = where[fmod]
        self.face_num = fnum.astype(np.int64)
        # each outer module's actuated faces, padded to a fixed width (padding: face 0, bit 7,
        # which no pump mask sets, so it adds nothing)
        per_mod = np.bincount(self.face_mod, minlength=len(surface))
        width = int(per_mod.max())
        self.mod_faces = np.zeros((len(surface), width), dtype=np.int64)
        self.mod_bits = np.full((len(surface), width), 7, dtype=np.int64)
        slot = np.zeros(len(surface), dtype=np.int64)
        for f, m in enumerate(self.face_mod):
            self.mod_faces[m, slot[m]] = f
            self.mod_bits[m, slot[m]] = self.face_num[f]
            slot[m] += 1
        self.nmod = np.bincount(cl.of_module, minlength=len(cl.codes)).astype(np.int64)
        self.surface_class = (cl.ext_mask != 0).astype(np.int64)
        # noise-free class sums for every (front, lines): the base the kernel corrects
        M = ctl.num_lines
        fr = np.arange(1 << nf, dtype=np.int64)
        rows = (fr[None, :] | (np.arange(1 << M, dtype=np.int64)[:, None] << nf)).ravel()   # row = front | L << nf
        front_r, lines_r = rows & ((1 << nf) - 1), rows >> nf
        idx = (cl.codes[None, :] + ((front_r[:, None] & cl.ext_mask[None, :]) << nf)
               + (lines_r[:, None] << (2 * nf)))
        masks = ctl.pump_table[idx]
        w, n = cl.wrench_and_count(masks)
        self.wtab2 = np.zeros(((1 << nf) << M, 6))
        self.ctab2 = np.zeros((1 << nf) << M, dtype=np.int64)
        self.wtab2[rows], self.ctab2[rows] = w, n
        self.flip = flip_cdf(nf, self.ps)
        self.alias_prob, self.alias_of = alias_table(flip_probs(nf, self.ps)[1:]) if self.ps > 0 else (z1, zi)
        interior = np.setdiff1d(np.arange(robot.n_modules), surface)
        if len(interior):
            codes_int = np.unique(cl.of_module[interior])
            fprob = np.diff(np.concatenate([[0.0], self.flip]))
            dist = np.zeros(1 << ctl.num_lines)
            dist[0] = 1.0
            for k in codes_int:
                n_k = int(np.sum(cl.of_module[interior] == k))
                q = np.zeros(1 << ctl.num_lines)
                d_true = 0                      # interior faces never see the goal
                for e, pe in enumerate(fprob):
                    q[int(self.line_table[int(cl.codes[k]) | ((d_true ^ e) << nf)])] += pe
                dist = _or_combine(dist, or_power(q, n_k))
            self.int_cdf = _cdf(dist)

    def sample_control(self, front: int, seed: int, trials: np.ndarray, step: int = 0):
        """(count (B,), lines (B,), wrench (B, 6)) of the noisy Boolean control at one step."""
        from mhpsim.engine import kernels
        if self.mode != kernels.MODE_NOISY:
            raise ValueError("sample_control needs a noisy Boolean plan")
        B = len(trials)
        count, lines, wrench = np.zeros(B, np.int64), np.zeros(B, np.int64), np.zeros((B, 6))
        kernels.sample_noisy(
            np.uint64(seed), int(step), np.array(trials, dtype=np.int64), int(front), int(self.setup.robot.n_faces),
            self.ps, self.pa, self.codes, self.ext_mask, self.nmod, self.surface_class, self.smod_class,
            self.mod_bits, self.mod_faces, self.int_cdf, self.flip, self.alias_prob, self.alias_of,
            self.line_table, self.pump_table, self.face_mod, self.face_num, self.per_face, self.wtab2, self.ctab2,
            count, lines, wrench)
        return count, lines, wrench

    def run(self, seed: int, trials: np.ndarray, q0: np.ndarray, threads: int | None = None):
        """Arrays (done_step, reached, final_dist, pump_count, final_g, status) for the trials."""
        from mhpsim.engine import kernels
        setup = self.setup
        robot, params = setup.robot, setup.params
        B = len(trials)
        out = (np.zeros(B, np.int64), np.zeros(B, np.bool_), np.zeros(B), np.zeros(B, np.int64),
               np.zeros((B, 3)), np.zeros(B, np.int64))
        trials = np.array(trials, dtype=np.int64, order="C", copy=True)
        q0 = np.array(q0, dtype=float, order="C", copy=True)
        goal = np.array([params.distance, 0.0, 0.0])

        def work(a, b):
            kernels.run_trials(
                int(self.mode), int(robot.dim), int(params.n_steps), int(setup.substeps), float(params.dt),
                float(1.0 / robot.mass),
                self.inertia, self.inertia_inv, goal,
                float(params.goal_radius), self.lo, self.hi, self.sides, self.pre, float(self.dcoef),
                self.front_axis, self.front_sign, self.offset, self.wtab, self.ctab,
                np.uint64(seed), trials[a:b], self.ps, self.pa, self.codes, self.ext_mask, self.nmod,
                self.surface_class, self.smod_class, self.mod_bits, self.mod_faces, self.int_cdf, self.flip, self.alias_prob, self.alias_of,
                self.line_table, self.pump_table, self.face_mod, self.face_num, self.per_face, self.wtab2,
                self.ctab2, self.Lam, self.tau_t, self.tau_r, self.Ap, self.Bp,
                q0[a:b], *(o[a:b] for o in out))

        n = min(threads or default_threads(), B)
        if n <= 1:
            work(0, B)
        else:       # small slices so that long and short trials balance across threads
            size = max(1, B // (4 * n))
            with ThreadPoolExecutor(n) as ex:
                list(ex.map(lambda a: work(a, min(a + size, B)), range(0, B, size)))
        return out


def _or_combine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distribution of x | y for independent x ~ a, y ~ b (both over 0..size-1)."""
    size = len(a)
    idx = np.arange(size)
    out = np.zeros(size)
    np.add.at(out, (idx[:, None] | idx[None, :]).ravel(), np.outer(a, b).ravel())
    return out
