"""Where a non-box robot's step goes: the sight-line pass (``kernels.occlusion_exceptions``) alone.

For one setting of the shapes study and one controller, the trials are recorded at every step
(``mhpsim.rollout``, stride 1), each step's body-frame goal is recovered from the recording, and
three things are timed on one thread over exactly those goals:

* the engine's whole step (``plan.run`` of the same trials: contact, sensing, lines, pumps, drag,
  integration);
* ``occlusion_exceptions`` alone (each step's plane ranks, the class inputs where the rank code
  changed, then the blocked faces and their exceptions, as the engine computes them; before
  2026-12-25 the class inputs were computed at every step, which the engine does not do: about
  0.7-0.8 µs of the 5.5-6.2 µs then reported on random-900-s9);
* ``candidate_bins`` alone (its first, vectorised pass).

Then per step, means and medians: the candidate faces (those whose class reads the goal in the
face's direction), the marked ones (a cell of the robot might block their bin), those the direction
tables cannot decide (traced: the last blocker's slab test, else a voxel traversal), and the traced
ones that are clear (a full traversal every step), the exceptions, how many of those had the
same inputs at the step before, and the candidates in front of their face whose table bin changed
since their last look (the engine reads a bin's table entries only then: ``kernels.table_entries``).  The harness is compiled like the engine, without
reference counting (``_nrt=False``): with it the same loop ran 18x slower.  Usage::

    python benchmarks/bench_sightlines.py [--trials 2] [LABEL [CONTROLLER]]

LABEL: a setting label of the shapes study (default random-900-s9); CONTROLLER default 3d-0sp.
"""
from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np

import mhpsim
from mhpsim.engine import kernels as K
from mhpsim.engine.trials import initial_quaternions, plan_for
from mhpsim.model import rotation
from mhpsim.studies import catalog


@numba.njit(_nrt=False, inline="always")
def _sight_pass(sense, geom, work, g, step, inputs, since):
    """The plane ranks at body-frame goal g and, where the rank code changed, the class inputs (as
    the engine's step: ``work.memo[0]``), then the blocked faces' exceptions (cleared again after, as
    the engine's step does); returns (their number, how many of them are exceptions with the same
    inputs as at the step before).  ``inputs``, ``since`` (N,): each module's exception inputs and
    the step it last was one (-2, -2 to start: step < 0 keeps no record)."""
    code = K.plane_ranks(sense, g, work.ranks)
    if work.memo[0] != code:
        K.kept_class_inputs(sense, work, code)
        work.memo[0] = code
    n = K.occlusion_exceptions(sense, geom, g, work.cls_idx, work, 0, code)
    same = 0
    for i in range(n):
        m = work.exc_list[i]
        if step >= 0:
            same += since[m] == step - 1 and inputs[m] == work.mod_idx[m]
            inputs[m], since[m] = work.mod_idx[m], step
        work.mod_idx[m] = -1
        work.exc_count[sense.mod_class[m]] = 0
    return n, same


@numba.njit(_nrt=False, inline="always")
def _last_slot(work):
    """The slot of the candidate list that the last occlusion pass used (:func:`K.code_slot`)."""
    lru = work.cand_lru
    s = 0
    for i in range(lru.shape[1] - 1):
        if lru[1, i] > lru[1, s]:
            s = i
    return s


@numba.njit(_nrt=False)
def _occlusion_loop(sense, geom, work, goals, none):
    for b in range(goals.shape[0]):
        _sight_pass(sense, geom, work, goals[b], -1, none, none)


@numba.njit(_nrt=False)
def _bins_loop(sense, geom, work, goals, none):
    nb = K._table_bins(sense)
    for b in range(goals.shape[0]):
        K._lattice_goal(geom, goals[b], work.gl)
        s = _last_slot(work)
        K.candidate_bins(work.occ_cgeo[s], work.occ_cand_ptr[s], work.gl, work.occ_z, work.occ_bin, nb, sense.nf)


@numba.njit(_nrt=False)
def _counts(sense, geom, work, goals, first, inputs, since, prevk, out):
    """out[b] = (candidates, marked, traced, traced and clear, exceptions, exceptions as at the
    step before, candidates in front whose table bin is not the one they were in at their last
    look) at goal b; ``first`` (B,): b starts a trial; ``prevk`` (O,) each face's last bin (-1)."""
    nf = sense.nf
    nb = K._table_bins(sense)
    for b in range(goals.shape[0]):
        if first[b]:
            for m in range(since.shape[0]):
                since[m] = -2
        n, same = _sight_pass(sense, geom, work, goals[b], b, inputs, since)
        out[b, 5] = same
        s = _last_slot(work)
        gl, cptr, geo, cand = work.gl, work.occ_cand_ptr[s], sense.occ_geo, work.occ_cand[s]
        marked = traced = clear = 0
        for f in range(nf):
            ax = f >> 1
            for i in range(cptr[f], cptr[f + 1]):
                o = cand[i]
                z = gl[ax] - geo[o, 0] if f & 1 else geo[o, 0] - gl[ax]
                if not z > 0.0 or nb == 0:
                    continue
                k = K._dir_bin(gl[(ax + 1) % 3] - geo[o, 1], gl[(ax + 2) % 3] - geo[o, 2], z, nb)
                out[b, 6] += prevk[o] != k
                prevk[o] = k
                if (sense.occ_bins[o, k >> 6] >> np.uint64(k & 63)) & np.uint64(1):
                    marked += 1
                    if K._marked_verdict(sense, o, z, k) == K.UNDECIDED:
                        traced += 1
                        if K.sight_blocked(geom.grid, sense.cells[sense.occ_mod[o]], f, gl) < 0:
                            clear += 1
        out[b, 0], out[b, 1], out[b, 2], out[b, 3], out[b, 4] = cptr[nf], marked, traced, clear, n


def body_goals(ro) -> np.ndarray:
    """(steps, 3) body-frame goals of every valid recorded step of a stride-1 rollout."""
    out = []
    for t in range(ro.valid.shape[0]):
        v = ro.valid[t]
        out.append(rotation.apply_t(rotation.matrix(ro.quat[t][v]), ro.goal[t][v] - ro.pos[t][v]))
    return np.ascontiguousarray(np.concatenate(out))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("label", nargs="?", default="random-900-s9")
    ap.add_argument("controller", nargs="?", default="3d-0sp")
    ap.add_argument("--trials", type=int, default=2)
    a = ap.parse_args(argv)
    if a.trials < 1:
        ap.error(f"--trials must be at least 1, got {a.trials}")
    found = [s for s in catalog.settings("shapes") if s["label"] == a.label]
    if not found:
        ap.error(f"no shapes-study setting labelled {a.label!r}")
    robot, params = catalog.resolve(found[0])
    ctl = mhpsim.controller(a.controller)
    load0 = os.getloadavg()[0]
    ro = mhpsim.rollout(robot, ctl, params, trials=a.trials, seed=7, stride=1)
    goals = body_goals(ro)
    plan = plan_for(robot, ctl, params)
    idx = np.arange(a.trials)
    q0 = initial_quaternions(robot, 7, idx)
    plan.run(7, idx[:1], q0[:1], threads=1)
    c = time.process_time()
    out, _ = plan.run(7, idx, q0, threads=1)
    engine = (time.process_time() - c) / out.done_step.sum() * 1e9
    work = plan.new_works()[0]
    res = {}
    for name, fn in (("occlusion_exceptions", _occlusion_loop), ("candidate_bins", _bins_loop)):
        none = np.zeros(0, np.int64)
        fn(plan.sense, plan.geometry, work, goals[:4], none)          # compile
        c = time.process_time()
        fn(plan.sense, plan.geometry, work, goals, none)
        res[name] = (time.process_time() - c) / len(goals) * 1e9
    cnt = np.zeros((len(goals), 7), np.int64)
    first = np.zeros(len(goals), bool)
    first[np.cumsum(ro.valid.sum(1))[:-1]] = True
    first[0] = True
    n_mod = robot.n_modules
    _counts(plan.sense, plan.geometry, work, goals, first, np.full(n_mod, -2, np.int64), np.full(n_mod, -2, np.int64),
            np.full(plan.sense.occ_mod.shape[0], -1, np.int64), cnt)
    print(f"{a.label} ({robot.n_modules} modules, {plan.sense.occ_mod.shape[0]} occludable faces), {a.controller}, "
          f"{a.trials} trials, {len(goals)} steps; load average {load0:.2f} -> {os.getloadavg()[0]:.2f}")
    print(f"  engine step {engine:8.0f} ns; occlusion_exceptions {res['occlusion_exceptions']:8.0f} ns; "
          f"candidate_bins {res['candidate_bins']:6.0f} ns (CPU of one thread per step)")
    for j, what in enumerate(("candidates", "marked", "traced", "traced and clear", "exceptions",
                              "same as step before", "bins changed")):
        print(f"  {what:18s} mean {cnt[:, j].mean():7.1f}  median {np.median(cnt[:, j]):6.0f} per step")


if __name__ == "__main__":
    main()
