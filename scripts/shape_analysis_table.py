"""The quasi-static shape analysis (`mhpsim analyze CTL --shape S`) beside measured trials.

    python scripts/shape_analysis_table.py [STARTS] [TRIALS] [SHAPE ...] [--controllers A,B]

(--controllers: the 3D controllers, names or .ctl paths; default 3d-5sp,3d-nonconvex.)

For each shape and controller: the analysis's predicted success (fraction of STARTS start
directions whose quasi-static goal path ends in a face-1 contact) and its other endings,
next to TRIALS dynamic trials of `mhpsim.run` in the shapes study's setting (D = 8 body
lengths, T scaled, c_d = 20, seed 0).  Prints a markdown table (docs/analysis.md).
"""
import sys
import time

import mhpsim
from mhpsim.analysis.shapegraph import shape_graph
from mhpsim.model.library import resolve
from mhpsim.model.params import Params
from mhpsim.studies.catalog import shape_setting

DEFAULT = ["l", "t", "cup", "ring", "dumbbell", "plus", "random-100-s1", "random-200-s2", "random-200-s2-oc",
           "random-500-s5"]


def main(argv):
    argv = list(argv)
    ctls3 = ("3d-5sp", "3d-nonconvex")
    if "--controllers" in argv:           # --controllers A,B: the 3D controllers (names or .ctl paths)
        i = argv.index("--controllers")
        ctls3 = tuple(argv[i + 1].split(","))
        del argv[i:i + 2]
    starts = int(argv[0]) if argv else 100
    trials = int(argv[1]) if len(argv) > 1 else 100
    shapes = argv[2:] or DEFAULT
    print(f"| shape | controller | predicted success (quasi-static, {starts} starts) | other endings | "
          f"measured success ({trials} trials) | reached | analysis s |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name in shapes:
        st = shape_setting(name)
        robot = resolve(name)
        params = Params(distance=st["distance"], duration=st["duration"])
        for ctl in ctls3 if robot.dim == 3 else ("2d-0sp", "2d-1sp"):
            c = mhpsim.controller(ctl)
            t0 = time.process_time()
            g = shape_graph(c, robot, params, starts=starts, resolution=0.1)
            t = time.process_time() - t0
            df = mhpsim.run(robot, c, params, trials=trials, seed=0, threads=1)
            other = ", ".join(f"{k} {v}" for k, v in g.outcomes.items() if v and k != "reaches") or "-"
            print(f"| {name} | {ctl} | {100 * g.predicted_success:.0f}% | {other} | {100 * df.success.mean():.0f}% | "
                  f"{100 * df.reached.mean():.0f}% | {t:.0f} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
