"""Controllers on random polycubes that are not in the shapes study (held-out seeds), or on the study's shapes.

The shapes study's random polycubes are ``random-N-sS[-oc]`` with N = 100, 200, ..., 1000 and
seeds S = 1..10 (docs/studies.md).  This script runs the same sizes with seeds S + OFFSET
(default 20: seeds 21..30), each plain and orthogonally convex, in the study's setting
(``mhpsim.studies.catalog.shape_setting``: D = 8 body lengths, T scaled), seed 0, and prints
success with the failures split into wrong-face contacts (w) and timeouts (t)::

    python scripts/nonconvex_heldout.py [--trials 100] [--offset 20] [--study] CONTROLLER [CONTROLLER ...]

With ``--study`` it runs the shapes study's own 3D settings instead (every library shape and the
20 study polycubes).  A controller is a registered name or a .ctl path (the variants compared in
docs/controllers.md "3D-nonconvex" are in docs/controllers/variants/).
"""
from __future__ import annotations

import argparse
import os
import time

import mhpsim
from mhpsim.studies.catalog import shape_setting


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--offset", type=int, default=20)
    ap.add_argument("--study", action="store_true", help="the shapes study's 3D settings instead")
    ap.add_argument("controllers", nargs="+")
    a = ap.parse_args(argv)
    ctls = [mhpsim.controller(c) for c in a.controllers]
    load0, t0 = os.getloadavg(), time.perf_counter()
    print(f"{'shape':20s} " + "  ".join(f"{c:>20s}" for c in a.controllers))
    rates = [[] for _ in ctls]
    if a.study:
        from mhpsim.studies.catalog import _shapes
        names = [st["shape"] for st in _shapes() if mhpsim.shape(st["shape"]).dim == 3]
    else:
        names = [f"random-{n}-s{seed}{'-oc' if oc else ''}"
                 for n, seed in zip(range(100, 1001, 100), range(1 + a.offset, 11 + a.offset)) for oc in (False, True)]
    for name in names:
        s = shape_setting(name)
        robot = mhpsim.shape(name)
        p = mhpsim.Params(distance=s["distance"], duration=s["duration"])
        cells = []
        for i, c in enumerate(ctls):
            df = mhpsim.run(robot, c, p, trials=a.trials, seed=0)
            wrong = int((df.reached & ~df.success).sum())
            timeout = int((~df.reached).sum())
            rates[i].append(float(df.success.mean()))
            cells.append(f"{100 * df.success.mean():5.0f}% ({wrong:3d}w {timeout:3d}t)")
        print(f"{name:20s} " + "  ".join(f"{x:>20s}" for x in cells), flush=True)
    print(f"{'mean':20s} " + "  ".join(f"{100 * sum(r) / len(r):19.1f}%" for r in rates))
    print(f"{'worst':20s} " + "  ".join(f"{100 * min(r):19.0f}%" for r in rates))
    load1 = os.getloadavg()
    print(f"{a.trials} trials per cell, {time.perf_counter() - t0:.0f} s wall, load {load0[0]:.2f} -> {load1[0]:.2f}")


if __name__ == "__main__":
    main()
