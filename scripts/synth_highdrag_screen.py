"""The diagonal space's classes at the binding setting of issue #15's target grid: every
symmetry class of ``sat_search(3, 3, reversal=True, diagonal=True, max_path=K)`` simulated
at c_d = 1.2^26 (the paper's D = 85.5 cm, T = 1200 s, 10^3 box) with SCREEN trials on
seed 0, then the TOP best of them with 1000 held-out trials on seed 1 (docs/synthesis.md
"Diagonal turns").  Two worker processes; one thread each.

    python scripts/synth_highdrag_screen.py K SCREEN TOP
    python scripts/synth_highdrag_screen.py sample TRIALS SEED CTL [CTL ...]

Prints the number of classes, the distribution of the screen, and the TOP confirmed rows
(class index, longest far-field path, lines, held-out success, its median time).  ``sample``:
the success of given controllers at c_d = 1.2^26 on TRIALS trials of seed SEED, with a 95%
interval (an independent sample for controllers chosen on other seeds).
"""
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import mhpsim
from mhpsim.controllers import from_text
from mhpsim.controllers import synthesis as sy

BOX = mhpsim.box((10, 10, 10))
HIGH = mhpsim.Params(drag=1.2 ** 26)


def _run(job):
    i, text, trials, seed = job
    df = mhpsim.run(BOX, from_text(text), HIGH, trials=trials, seed=seed, threads=1)
    return i, float(df.success.mean()), float(np.nanmedian(df.time)) if df.success.any() else None


def sample(trials, seed, names):
    for name in names:
        df = mhpsim.run(BOX, mhpsim.controller(name), HIGH, trials=trials, seed=seed)
        p = float(df.success.mean())
        half = 1.96 * (p * (1 - p) / trials) ** 0.5
        print(f"{name:44s} {trials} trials at c_d = 1.2^26, seed {seed}: {p:.4f} +- {half:.4f}; "
              f"median time {np.nanmedian(df.time):.0f} s", flush=True)


def main(argv):
    if argv and argv[0] == "sample":
        return sample(int(argv[1]), int(argv[2]), argv[3:])
    k, screen, top = (int(x) for x in argv)
    cands, complete = sy.sat_search(3, 3, limit=10 ** 6, reversal=True, diagonal=True, max_path=k, by_class=True)
    texts = [c.to_ctl(f"class-{i}") for i, c in enumerate(cands)]
    print(f"max_path {k}: {len(cands)} classes ({sum(c.n_variants for c in cands):,} with ordered lines), "
          f"complete: {complete}", flush=True)
    with ProcessPoolExecutor(2) as ex:
        scr = list(ex.map(_run, [(i, t, screen, 0) for i, t in enumerate(texts)], chunksize=16))
        print("screen at c_d = 1.2^26, seed 0:", sorted(Counter(s for _, s, _ in scr).items())[-6:], flush=True)
        best = [i for i, _, _ in sorted(scr, key=lambda r: -r[1])[:top]]
        conf = sorted(ex.map(_run, [(i, texts[i], 1000, 1) for i in best]), key=lambda r: -r[1])
    for i, s, t in conf[:20]:
        print(f"class {i:6d} path {cands[i].longest_path} lines {cands[i]._lines_text():24s} "
              f"held-out {s:.3f} (1000 trials, seed 1) median time {t:.0f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
