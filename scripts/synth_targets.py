"""Issue #15's 3d-synth target for given controllers: success per setting over drag
c_d = 1.2^k, k = 1 ... 26 (D = 8 body lengths), and distances 2, 8 and 32 body lengths
(c_d = 20), on the paper's 10x10x10 box, TRIALS trials per setting (seed 0; T = 1200 s,
scaled with the distance as in the distance study); with --resolution also the
resolution study's boxes (n^3 modules of 10/n cm, n = 2 ... 64, c_d = 20, D = 85.5 cm).

    python scripts/synth_targets.py [--resolution] TRIALS CTL [CTL ...]

Prints one row per controller: the worst setting and its success, and the successes at
the low-drag end and at 32 body lengths; the target is a worst case of at least 95%.
"""
import sys
import time

import mhpsim


def settings():
    L = 10.0
    out = [(f"c_d=1.2^{k}", {"drag": 1.2 ** k, "distance": 85.5, "duration": 1200.0}) for k in range(1, 27)]
    for bl in (2, 8, 32):
        d = bl * L + L / 2 + 0.5
        out.append((f"D={bl} BL", {"drag": 20.0, "distance": d, "duration": max(1200.0, round(1200.0 * d / 85.5, 1))}))
    return out


def main(argv):
    resolution = "--resolution" in argv
    argv = [a for a in argv if a != "--resolution"]
    trials, names = int(argv[0]), argv[1:]
    robot = mhpsim.box([10, 10, 10])
    for name in names:
        ctl = mhpsim.controller(name)
        t0 = time.process_time()
        res = {}
        for label, kw in settings():
            df = mhpsim.run(robot, ctl, mhpsim.Params(**kw), trials=trials, seed=0)
            res[label] = float(df.success.mean())
        worst = min(res, key=res.get)
        low = " ".join(f"{res[f'c_d=1.2^{k}']:.2f}" for k in range(1, 7))
        print(f"{ctl.name:18s} worst {res[worst]:.2f} at {worst:10s} | c_d=1.2^1..6: {low} | D=2,8,32 BL: "
              f"{res['D=2 BL']:.2f} {res['D=8 BL']:.2f} {res['D=32 BL']:.2f} | {time.process_time() - t0:.0f} s CPU",
              flush=True)
        print("   drag  " + " ".join(f"{res[f'c_d=1.2^{k}']:.2f}" for k in range(1, 27)), flush=True)
        if resolution:
            out = []
            for n in (2, 4, 8, 16, 32, 64):
                df = mhpsim.run(mhpsim.box([n, n, n], module_size=10.0 / n), ctl, mhpsim.Params(), trials=trials, seed=0)
                out.append(f"{n}:{df.success.mean():.2f}")
            print("   resolution " + " ".join(out), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
