"""Speed of the compiled path against the NumPy reference path (issue #7 targets).

    python benchmarks/bench_speed.py [--repeats 3] [--json out.json] [--plot docs/img/performance.png]

Every figure is a median over ``--repeats`` runs and is printed next to the reference
path's figure from the same run (as a ratio).  Trial-steps per second count the
control steps every trial actually ran.  The machine is shared: expect a few percent
of noise; the ratios are steadier than the absolute figures.

Sections:
1. noise-free default batch (10x10x10, c_d = 20, 100 trials), 3d-2sp and 3d-0sp;
2. actuation and sensor noise P = 0.1 (compiled: grouped draws, exact in distribution;
   reference: the per-module path with one draw per sensor);
3. module count: cost per trial-step from 4^3 to 64^3 (fixed 400-step trials that do
   not reach the goal), and one trial of a 100^3 robot (peak memory of a fresh process);
4. trial count and noise level;
5. ``mhpsim run --trials 1`` wall time in a fresh process (Numba cache warm, and cold
   with an empty cache directory).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

from mhpsim import controllers
from mhpsim.model.robot import box
from mhpsim.model.params import Params
from mhpsim.engine.trials import run_trials


def steps_of(rows, dt=0.1):
    return sum(round((r["time"] if r["reached"] else r["duration"]) / dt) + 1 for r in rows)


def rate(robot, name, params, trials, path, repeats, seed=0):
    """(median trial-steps/s, median wall s) of run_trials."""
    ctl = controllers.get(name)
    run_trials(robot, ctl, Params(**{**params.as_dict(), "duration": 1.0}), trials=1, path=path)   # warm-up
    rates, walls = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        rows = run_trials(robot, ctl, params, trials=trials, seed=seed, path=path)
        wall = time.perf_counter() - t0
        rates.append(steps_of(rows, params.dt) / wall)
        walls.append(wall)
    return statistics.median(rates), statistics.median(walls)


def line(label, fast, ref=None):
    s = f"{label:<52s} {fast[0]:>12,.0f} trial-steps/s  ({fast[1]:.2f} s)"
    if ref is not None:
        s += f"   reference {ref[0]:>9,.0f}/s   x{fast[0] / ref[0]:,.1f}"
    print(s, flush=True)


def peak_rss_of(code: str) -> tuple[float, float]:
    """(peak resident MiB, wall s) of a fresh Python process running ``code``."""
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code + "\nimport resource; print(resource.getrusage("
                          "resource.RUSAGE_SELF).ru_maxrss)"], capture_output=True, text=True, check=True)
    return int(out.stdout.split()[-1]) / 1024, time.perf_counter() - t0


def cli_time(env=None, repeats=3) -> float:
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "mhpsim.cli", "run", "--trials", "1"], check=True,
                       capture_output=True, env=env)
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", help="write all figures to this JSON file")
    ap.add_argument("--plot", help="write the scaling plot (PNG) here")
    ap.add_argument("--skip-cold", action="store_true", help="skip the cold-cache CLI timing")
    ap.add_argument("--only", type=int, nargs="*", help="run only these sections (1-5)")
    a = ap.parse_args(argv)
    only = set(a.only or [1, 2, 3, 4, 5])
    R = a.repeats
    res = {"repeats": R, "cpus": os.cpu_count()}
    r10 = box((10, 10, 10))

    if 1 in only:
        section1(r10, R, res)
    if 2 in only:
        section2(r10, R, res)
    if 3 in only:
        section3(R, res)
    if 4 in only:
        section4(r10, R, res)
    if 5 in only:
        section5(a, R, res)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=1)
    if a.plot and {3, 4} <= only:
        plot(res, a.plot)


def section1(r10, R, res):
    print("== 1. noise-free default batch: 10x10x10, c_d 20, 100 trials (reference: 10 trials of 200 steps)")
    for name in ("3d-2sp", "3d-0sp"):
        fast = rate(r10, name, Params(), 100, "auto", R)
        ref = rate(r10, name, Params(duration=20.0), 10, "reference", R)
        line(f"{name}", fast, ref)
        res[f"noise_free/{name}"] = {"compiled": fast[0], "reference": ref[0], "wall_s": fast[1]}



def section2(r10, R, res):
    print("== 2. actuation and sensor noise P = 0.1, 100 trials (reference: per-module, 10 trials of 200 steps)")
    noisy = dict(actuation_noise=0.1, sensor_noise=0.1)
    for name in ("3d-2sp", "3d-0sp"):
        fast = rate(r10, name, Params(**noisy), 100, "auto", R)
        ref = rate(r10, name, Params(duration=20.0, **noisy), 10, "per-module", R)
        line(f"{name} P=0.1", fast, ref)
        res[f"noisy/{name}"] = {"compiled": fast[0], "per_module": ref[0], "wall_s": fast[1]}



def section3(R, res):
    print("== 3. module count: 3d-2sp, 40 trials (c_d 20, goal 10 body lengths away, so no trial ends early);")
    print("   steady cost per trial-step = (wall of 2400-step trials - wall of 400-step trials) / extra trial-steps,")
    print("   so the per-call setup (tables, contact classes: once per call) is reported apart")
    sizes = (4, 6, 10, 16, 24, 32, 48, 64)
    res["modules"] = {}
    for n in sizes:
        r = box((n, n, n))
        short = Params(distance=10.0 * n + 0.5, duration=40.0)
        long_ = Params(distance=10.0 * n + 0.5, duration=240.0)
        fs, ws = rate(r, "3d-2sp", short, 40, "auto", R)
        fl, wl = rate(r, "3d-2sp", long_, 40, "auto", R)
        steady = 40 * 2000 / max(wl - ws, 1e-9)
        setup_s = ws - 40 * 401 / steady
        ref = rate(r, "3d-2sp", Params(distance=10.0 * n + 0.5, duration=2.0), 2, "reference", 1) if n <= 32 else None
        line(f"{n}^3 = {n ** 3} modules (steady; per-call setup {setup_s:.3f} s)", (steady, wl), ref)
        res["modules"][n] = {"compiled": steady, "setup_s": setup_s, "reference": ref[0] if ref else None}
    ratio = res["modules"][10]["compiled"] / res["modules"][64]["compiled"]
    print(f"steady cost per trial-step, 64^3 / 10^3: {ratio:.2f}x")
    res["cost_64_over_10"] = ratio
    rss, wall = peak_rss_of(
        "from mhpsim.lattice import box; from mhpsim.params import Params; from mhpsim import controllers\n"
        "from mhpsim.trials import run_trials\n"
        "r = box((100, 100, 100)); rows = run_trials(r, controllers.get('3d-2sp'), Params(distance=1000.5, "
        "duration=20.0), trials=1)\nassert len(rows) == 1")
    print(f"100^3 = 1,000,000 modules, one trial of 200 steps: peak RSS {rss:,.0f} MiB, {wall:.1f} s in all "
          "(most of it building the robot)")
    res["million"] = {"peak_rss_mib": rss, "wall_s": wall}



def section4(r10, R, res):
    print("== 4a. trial count: 3d-2sp, 10x10x10, c_d 20")
    res["trials"] = {}
    for n in (1, 4, 16, 100, 400):
        fast = rate(r10, "3d-2sp", Params(), n, "auto", R)
        line(f"{n} trials", fast)
        res["trials"][n] = fast[0]
    print("== 4b. noise level P (actuation = sensor): 3d-2sp, 10x10x10, 100 trials of 600 steps")
    res["noise"] = {}
    for P in (0.0, 0.001, 0.01, 0.05, 0.1, 0.2, 0.5):
        fast = rate(r10, "3d-2sp", Params(duration=60.0, actuation_noise=P, sensor_noise=P), 100, "auto", R)
        line(f"P = {P:g}", fast)
        res["noise"][P] = fast[0]



def section5(a, R, res):
    print("== 5. mhpsim run --trials 1 (fresh process)")
    warm = cli_time(repeats=R)
    print(f"warm Numba cache: {warm:.2f} s")
    res["cli_warm_s"] = warm
    if not a.skip_cold:
        with tempfile.TemporaryDirectory() as d:
            env = {**os.environ, "NUMBA_CACHE_DIR": d}
            cold = cli_time(env=env, repeats=1)
        print(f"cold (empty cache directory, compiles once): {cold:.2f} s")
        res["cli_cold_s"] = cold


def plot(res, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    n = sorted(int(k) for k in res["modules"])
    m = [k ** 3 for k in n]
    ax[0].loglog(m, [res["modules"][k]["compiled"] if k in res["modules"] else res["modules"][str(k)]["compiled"]
                     for k in n], "o-", label="compiled")
    refs = [(k ** 3, (res["modules"].get(k) or res["modules"][str(k)])["reference"]) for k in n]
    refs = [(x, y) for x, y in refs if y]
    ax[0].loglog([x for x, _ in refs], [y for _, y in refs], "s--", label="reference (per module)")
    ax[0].set(xlabel="modules", ylabel="trial-steps / s", title="module count (3d-2sp, noise-free)")
    ax[0].legend()
    t = sorted(float(k) for k in res["trials"])
    ax[1].semilogx(t, [res["trials"].get(int(k)) or res["trials"][str(int(k))] for k in t], "o-")
    ax[1].set(xlabel="trials per call", ylabel="trial-steps / s", title="trial count (10^3, noise-free)")
    p = sorted(float(k) for k in res["noise"])
    vals = [res["noise"].get(k) or res["noise"][str(k)] for k in p]
    ax[2].plot([max(k, 1e-4) for k in p], vals, "o-")
    ax[2].set_xscale("log")
    ax[2].set(xlabel="noise P (actuation = sensor; 0 plotted at 1e-4)", ylabel="trial-steps / s",
              title="noise level (10^3)")
    for x in ax:
        x.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
