"""Issue #15's 3d-synth target for given controllers: success per setting of the target
grid (``synthesis.grid(3, "target")``: the paper's drag study c_d = 1.2^1 ... 1.2^26 at
D = 85.5 cm, T = 1200 s, and its distance study: 2, 8 and 32 body lengths with T = 300,
1200 and 4800 s), on the paper's 10x10x10 box, TRIALS trials per setting (seed 0); with
--resolution also the resolution study's boxes (n^3 modules of 10/n cm, n = 2 ... 64,
c_d = 20, D = 85.5 cm).

    python scripts/synth_targets.py [--resolution] [--seed S] TRIALS CTL [CTL ...]

``--seed S`` (default 0, the synthesis's own seed) reruns the grid on other trials: a held-out
check of a controller chosen on seed 0.

Prints one row per controller: the worst setting and its success, the successes at the
low-drag end and at the three distances, and the 95th percentile of the completion time
at the highest drag; the target is a worst case of at least 95%.
"""
import sys
import time

import numpy as np

import mhpsim
from mhpsim.controllers import synthesis as sy


def main(argv):
    resolution = "--resolution" in argv
    argv = [a for a in argv if a != "--resolution"]
    seed = 0
    if "--seed" in argv:
        i = argv.index("--seed")
        seed = int(argv[i + 1])
        argv = argv[:i] + argv[i + 2:]
    trials, names = int(argv[0]), argv[1:]
    robot = mhpsim.box([10, 10, 10])
    for name in names:
        ctl = mhpsim.controller(name)
        t0 = time.process_time()
        res, t95 = {}, None
        for st in sy.grid(3, "target"):
            df = mhpsim.run(robot, ctl, mhpsim.Params(drag=st["drag"], distance=st["distance"],
                                                      duration=st["duration"]), trials=trials, seed=seed)
            res[st["label"]] = float(df.success.mean())
            if st["label"] == "drag 1.2^26" and df.success.any():
                t95 = float(np.percentile(df.time[df.success], 95))
        worst = min(res, key=res.get)
        low = " ".join(f"{res[f'drag 1.2^{k}']:.2f}" for k in range(1, 7))
        print(f"{ctl.name:18s} worst {res[worst]:.2f} at {worst:14s} | c_d=1.2^1..6: {low} | D=2,8,32 BL: "
              f"{res['distance 2 BL']:.2f} {res['distance 8 BL']:.2f} {res['distance 32 BL']:.2f} | "
              f"95th pct time at 1.2^26: {t95 if t95 is None else round(t95)} s | {time.process_time() - t0:.0f} s CPU",
              flush=True)
        print("   drag  " + " ".join(f"{res[f'drag 1.2^{k}']:.2f}" for k in range(1, 27)), flush=True)
        if resolution:
            out = []
            for n in (2, 4, 8, 16, 32, 64):
                df = mhpsim.run(mhpsim.box([n, n, n], module_size=10.0 / n), ctl, mhpsim.Params(), trials=trials, seed=seed)
                out.append(f"{n}:{df.success.mean():.2f}")
            print("   resolution " + " ".join(out), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
