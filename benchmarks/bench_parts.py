"""Parts of a trial-step, measured alone: drag per evaluation on recorded twists, and the
sight-line verdicts of the direction tables per step (docs/performance.md).

* drag: the 10^3 box with 3D-2SP, the body-frame twists of 20 recorded trials (every step) with
  a static goal and with a goal moving at 0.5 v_inf (linear) -- the chases rotate more, and a
  rotating robot's drag costs more; CPU time per ``kernels.drag_wrench`` call, median of
  ``--repeats`` passes over all twists, one thread;
* drag of the 1,000-module random polycube of bench_engine.py (seed 7) on the twists of 2
  recorded 3D-0SP trials (its outer faces in rectangles and columns, docs/model.md §9);
* sight lines: the 1,000-module random polycube of bench_engine.py (seed 7) under 3D-0SP,
  the body-frame goals of 2 recorded trials: per step, the occludable faces whose class
  reads the goal, and how many of them the tables decide clear / blocked and how many the
  traversal decides.

Usage::

    python benchmarks/bench_parts.py [--repeats 7] [--json out.json]
"""
from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import arguments, finish  # noqa: E402
from bench_engine import random_polycube  # noqa: E402

import numpy as np
from numba import njit

import mhpsim
from mhpsim.engine import kernels
from mhpsim.engine.plan import new_drag_memo
from mhpsim.engine.trials import plan_for
from mhpsim.model.rotation import matrix


@njit(cache=False)
def _drag_pass(drag, memo, tw):
    s = 0.0
    for i in range(tw.shape[0]):
        d = kernels.drag_wrench(drag, memo, tw[i, 0], tw[i, 1], tw[i, 2], tw[i, 3], tw[i, 4], tw[i, 5])
        s += d[0] + d[4]
    return s


@njit(cache=False)
def _verdicts(sense, geom, work, gs, out):
    nb = int(np.sqrt(sense.occ_depth.shape[1]) + 0.5)
    for k in range(gs.shape[0]):
        g = gs[k]
        gl = work.gl
        for j in range(3):
            gl[j] = g[j] / geom.module_size + geom.com_lattice[j]
        kernels.plane_ranks(sense, g, work.ranks)
        kernels.class_inputs(sense, work.ranks, work.cls_idx)
        for o in range(sense.occ_mod.shape[0]):
            m, f = sense.occ_mod[o], sense.occ_face[o]
            if not work.cls_idx[sense.mod_class[m]] & (1 << (sense.nf + f)):
                continue
            out[0] += 1
            cell = sense.cells[m]
            ax = f >> 1
            z = gl[ax] - (cell[ax] + 1) if f & 1 else cell[ax] - gl[ax]
            v = kernels.sight_table(sense, nb, o, z, gl[(ax + 1) % 3] - (cell[(ax + 1) % 3] + 0.5),
                                    gl[(ax + 2) % 3] - (cell[(ax + 2) % 3] + 0.5))
            if v == kernels.CLEAR:
                out[1] += 1
            elif v == kernels.BLOCKED:
                out[2] += 1
            elif kernels.sight_blocked(geom.grid, cell, f, gl) >= 0:
                out[3] += 1
            else:
                out[4] += 1


def _body_frame(ro, world):
    R = matrix(ro.quat[ro.valid])
    return np.ascontiguousarray(np.einsum("nji,nj->ni", R, world))


def _twists(ro):
    """(n, 6) body-frame (v, w) of every recorded step."""
    return np.ascontiguousarray(np.concatenate([_body_frame(ro, ro.vel[ro.valid]), ro.omega[ro.valid]], axis=1))


def _drag_ns(drag, tw, repeats):
    """Median CPU ns per drag evaluation over the twists (one pass each repeat, after a warm-up)."""
    memo = new_drag_memo(drag)
    _drag_pass(drag, memo, tw[:10])
    cpu = []
    for _ in range(repeats):
        c = time.process_time()
        _drag_pass(drag, memo, tw)
        cpu.append((time.process_time() - c) / len(tw))
    return statistics.median(cpu) * 1e9


def main(argv=None):
    a = arguments(__doc__, argv, repeats=7)
    load0 = os.getloadavg()
    rows, res = [], {}
    box, ctl = mhpsim.box((10, 10, 10)), mhpsim.controller("3d-2sp")
    for label, motion in (("static goal", "static"), ("linear 0.5 v_inf", f"linear:{0.5 * 20 ** -0.5!r}")):
        p = mhpsim.Params(goal_motion=motion)
        ro = mhpsim.rollout(box, ctl, p, trials=20, stride=1)
        tw = _twists(ro)
        ns = _drag_ns(plan_for(box, ctl, p).drag, tw, a.repeats)
        rot = float((np.linalg.norm(tw[:, 3:], axis=1) > 1e-3).mean())
        res[f"drag 10^3 box 3d-2sp {label}"] = {"ns_per_call": ns, "calls": len(tw), "rotating_fraction": rot}
        rows.append(f"drag, 10^3 box, 3D-2SP, {label:18s} {ns:6.0f} ns per evaluation ({len(tw):,} twists, "
                    f"rotating {100 * rot:.0f}%)")
    tree = random_polycube(1000, 7)
    c0 = mhpsim.controller("3d-0sp")
    p = mhpsim.Params(distance=8 * 2 * tree.bounding_radius, duration=600.0)
    ro = mhpsim.rollout(tree, c0, p, trials=2, stride=1)
    # the tree's drag: its small rectangles summed by column, on its recorded twists
    tw = _twists(ro)
    drag = plan_for(tree, c0, p).drag
    ns = _drag_ns(drag, tw, a.repeats)
    res["drag tree 1000 3d-0sp"] = {"ns_per_call": ns, "calls": len(tw), "rectangles": len(drag.rects),
                                    "columns": drag.cols.shape[1]}
    rows.append(f"drag, 1,000-module tree, 3D-0SP            {ns:6.0f} ns per evaluation ({len(tw):,} twists; "
                f"{len(drag.rects)} rectangles, {drag.cols.shape[1]} columns of small ones)")
    gs = _body_frame(ro, ro.goal[ro.valid] - ro.pos[ro.valid])
    plan = plan_for(tree, c0, p)
    (work,) = plan.new_works()
    out = np.zeros(5, np.int64)
    _verdicts(plan.sense, plan.geometry, work, gs, out)
    per = out / len(gs)
    res["tree 1000 sight lines per step"] = dict(zip(("facing", "table clear", "table blocked", "traced blocked",
                                                      "traced clear"), per.tolist()))
    rows.append(f"sight lines, 1,000-module tree, 3D-0SP, per step ({len(gs):,} steps): {per[0]:.0f} faces facing "
                f"the goal; tables: {per[1]:.0f} clear, {per[2]:.0f} blocked; traversal: {per[3]:.0f} blocked, "
                f"{per[4]:.0f} clear ({len(plan.sense.occ_mod)} occludable faces)")
    finish("engine parts benchmark", f"medians of {a.repeats} passes, one thread", load0, rows, res, a.json)


if __name__ == "__main__":
    main()
