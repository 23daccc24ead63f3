"""Engine speed for every kind of run, with the NumPy oracle as the reference in the same run.

Reports, per case, the CPU time per trial-step of one thread (``time.process_time``
around a single-threaded engine call: stable under machine load), the wall time,
the median of ``--repeats`` runs, and the load average before and after.  A
"trial-step" is one control step of one trial (contact check, sensing, control,
integration).  Usage::

    python benchmarks/bench_engine.py [--repeats 3] [--quick] [--json out.json]

Cases (10x10x10 robot, c_d 20, D 85.5 cm unless said):
  box noise-free 3d-2sp / 3d-0sp; box noise P=0.1 (sensor + actuation); box sensor P=0.5;
  box minus one corner module; a random tree-like polycube of 1,000 modules; the shapes study's
  random-1000-s10 in its setting under every 3D controller of that study; the example
  shapes next to a box of similar size; one call of mhpsim.run with 1 trial of 600 steps
  (fixed cost, warm process); building 64^3 and 100^3 boxes; and the oracle on a 3x3x3 box.
"""
from __future__ import annotations

import os
import resource
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import arguments, finish  # noqa: E402

import numpy as np

import mhpsim
from mhpsim.engine.trials import initial_quaternions, plan_for
from mhpsim.model.robot import Robot

ROOT = Path(__file__).resolve().parents[1]


def random_polycube(n: int, seed: int) -> Robot:
    """Grow a shape by random face attachment (benchmark input)."""
    g = np.random.default_rng(seed)
    occ = {(0, 0, 0)}
    cells = [(0, 0, 0)]
    steps = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    while len(cells) < n:
        c = cells[g.integers(len(cells))]
        d = steps[g.integers(6)]
        nc = (c[0] + d[0], c[1] + d[1], c[2] + d[2])
        if nc not in occ:
            occ.add(nc)
            cells.append(nc)
    return Robot(np.array(cells), dim=3, name=f"tree{n}")


def per_step(robot, ctl, params, trials, repeats, seed=0):
    """(median CPU ns per trial-step on one thread, median wall s, trial-steps)."""
    plan = plan_for(robot, ctl, params)
    idx = np.arange(trials)
    q0 = initial_quaternions(robot, seed, idx)
    plan.run(seed, idx[:1], q0[:1], threads=1)           # compile / warm
    cpu, wall, steps = [], [], 0
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        out, _ = plan.run(seed, idx, q0, threads=1)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
        steps = int(out.done_step.sum())
    return statistics.median(cpu) / steps * 1e9, statistics.median(wall), steps


def oracle_per_step(robot, ctl, params, trials):
    from mhpsim.engine import oracle
    idx = np.arange(trials)
    q0 = initial_quaternions(robot, 0, idx)
    c0 = time.process_time()
    out = oracle.run(robot, ctl, params, 0, idx, q0)
    return (time.process_time() - c0) / int(out["done_step"].sum()) * 1e9


def main(argv=None):
    a = arguments(__doc__, argv, repeats=3, quick=True)
    load0 = os.getloadavg()
    T = 20 if a.quick else 100
    P = mhpsim.Params
    box10 = mhpsim.box((10, 10, 10))
    corner = Robot(np.array([c for c in box10.cells.tolist() if c != [0, 0, 0]]), dim=3, name="10^3 minus corner")
    tree = random_polycube(1000, 7)
    c2, c0, c5 = (mhpsim.controller(n) for n in ("3d-2sp", "3d-0sp", "3d-5sp"))
    res = {}
    rows = []

    def case(label, robot, ctl, params, trials=T):
        ns, wall, steps = per_step(robot, ctl, params, trials, a.repeats)
        res[label] = {"cpu_ns_per_trial_step": ns, "wall_s": wall, "trial_steps": steps}
        rows.append(f"{label:48s} {ns:9.0f} ns/trial-step (CPU, 1 thread)  wall {wall:7.3f} s  {steps:>9,} trial-steps")
        return ns

    case("box 10^3 noise-free 3d-2sp", box10, c2, P())
    case("box 10^3 noise-free 3d-0sp", box10, c0, P())
    case("box 10^3 noise-free 3d-5sp", box10, c5, P())
    case("box 10^3 sensor+actuation P=0.1 3d-2sp", box10, c2, P(sensor_noise=0.1, actuation_noise=0.1), T // 2)
    case("box 10^3 sensor P=0.5 3d-0sp", box10, c0, P(sensor_noise=0.5), T // 4)
    case("10^3 minus corner noise-free 3d-2sp", corner, c2, P())
    case("10^3 minus corner noise-free 3d-0sp", corner, c0, P())
    case("tree polycube 1000 noise-free 3d-0sp", tree, c0, P(distance=8 * 2 * tree.bounding_radius, duration=600.0), T // 5)
    case("tree polycube 1000 noise-free 3d-5sp", tree, c5, P(distance=8 * 2 * tree.bounding_radius, duration=600.0), T // 5)
    # the shapes study's largest shape in its setting (D = 8 body lengths, T scaled), every 3D controller
    from mhpsim.studies.catalog import shape_distance_duration
    big = mhpsim.shape("random-1000-s10")
    d_big, t_big = shape_distance_duration(big)
    for name in ("3d-0sp", "3d-2sp", "3d-5sp", "3d-nonconvex", "centralized"):
        case(f"random-1000-s10 (shapes study) {name}", big, mhpsim.controller(name), P(distance=d_big, duration=t_big),
             max(2, T // 10))
    for f in sorted((ROOT / "examples" / "shapes").glob("*")):
        r = mhpsim.shape(f)
        ctl = mhpsim.controller("3d-0sp" if r.dim == 3 else "2d-0sp")
        n = max(1, round(r.n_modules ** (1 / r.dim)))
        bx = mhpsim.box((n,) * r.dim)
        p = P(distance=10.0, duration=200.0)
        ns = case(f"shape {f.name} ({r.n_modules} modules) 0sp", r, ctl, p)
        nb = case(f"box {'x'.join([str(n)] * r.dim)} ({bx.n_modules} modules) 0sp", bx, ctl, p)
        res[f"ratio {f.name} / box"] = ns / nb
        rows.append(f"{'':48s} shape / box: {ns / nb:.2f}x")
    # fixed cost of one small call on a warm process
    small = mhpsim.box((10, 10, 10))
    p600 = P(duration=60.0)
    mhpsim.run(small, c2, p600, trials=1)
    ts = []
    for _ in range(20):
        t0 = time.perf_counter()
        mhpsim.run(small, c2, p600, trials=1, threads=1)
        ts.append(time.perf_counter() - t0)
    steps600 = 600
    ns_box = res["box 10^3 noise-free 3d-2sp"]["cpu_ns_per_trial_step"]
    fixed = statistics.median(ts) - steps600 * ns_box * 1e-9
    res["run 1 trial x 600 steps: wall"] = statistics.median(ts)
    res["run 1 trial x 600 steps: fixed cost"] = fixed
    rows.append(f"{'mhpsim.run, 1 trial of 600 steps (warm)':48s} wall {statistics.median(ts) * 1e3:7.2f} ms, "
                f"fixed cost {fixed * 1e3:.2f} ms (wall minus 600 x the per-step CPU time)")
    # building big boxes
    for n in (64, 100):
        t0 = time.perf_counter()
        r = mhpsim.box((n, n, n), module_size=10 / n)
        _ = (r.neighbours, r.contact, r.inertia, r.bounding_radius, r.ext_centre, r.occupancy)
        dt = time.perf_counter() - t0
        res[f"build {n}^3"] = dt
        rows.append(f"{'build box ' + str(n) + '^3 (robot and its faces)':48s} {dt:7.3f} s, peak RSS so far "
                    f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    # the oracle, in the same run, on a small case both can do
    b3 = mhpsim.box((3, 3, 3))
    ps = P(distance=10.0, duration=60.0)
    ns_e = case("box 3^3 noise-free 3d-2sp (engine)", b3, c2, ps, 20)
    ns_o = oracle_per_step(b3, c2, ps, 5)
    res["oracle box 3^3 3d-2sp"] = ns_o
    rows.append(f"{'box 3^3 noise-free 3d-2sp (NumPy oracle)':48s} {ns_o:9.0f} ns/trial-step; engine is {ns_o / ns_e:,.0f}x faster")
    finish("engine benchmark", f"medians of {a.repeats} runs", load0, rows, res, a.json)


if __name__ == "__main__":
    main()
