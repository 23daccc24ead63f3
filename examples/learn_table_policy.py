"""Learn a shared per-module policy by a genetic search on the engine (issue #16).

    python examples/learn_table_policy.py [--minutes 15] [--lines 2] [--out learned.ctl] [--seed 0]

**The policy** is one table shared by every module, the line-gated form of
docs/synthesis.md: each line j is driven by a module when any of the goal sensors of a
set of faces S_j sees the goal (a truth table from d to line drives); each pump of face i
runs, for each pattern of the M <= 2 lines, under one rule read from the module's
contact bits: off, every module with face i outside (~c_i), or those with face i and
an adjacent face k outside (~c_i ~c_k) -- a truth table from (lines, c) to pumps.  A
genome is the M line sets (6 bits each) and one rule per (line pattern, face).

**The search** (NumPy only, no PyTorch): a population of random genomes; fitness on
training trials of the 10^3 box in the paper's default setting (c_d = 20, D = 85.5 cm,
T = 1200 s) run on the engine (``mhpsim.run``, training seeds 1000 + generation: every
generation sees new trials), fitness = success rate + 0.5 x mean progress (1 - final
distance / D) so that near misses count; tournament selection, uniform crossover,
per-gene mutation, the best kept.  Stops after ``--minutes`` of wall time.  The best
genome is written as a .ctl file and evaluated on 100 **held-out** trials (seed 0,
never used in training).

Nothing here knows the paper's controllers: the initial population is random.
"""
import argparse
import sys
import time

import numpy as np

import mhpsim
from mhpsim.controllers import from_text
from mhpsim.controllers.synthesis import line_gated_ctl, rules

DIM = 3
FACES = list(range(2 * DIM))
RULES = [rules(DIM, f) for f in FACES]          # 6 rules per face: off, all, 4 edges


def random_genome(rng, M):
    lines = rng.integers(1, 2 ** len(FACES) - 1, size=M)            # non-empty proper face sets
    table = rng.integers(0, len(RULES[0]), size=(2 ** M, len(FACES)))
    return lines, table


def ctl_text(genome, name="learned"):
    lines, table = genome
    M = len(lines)
    S = [tuple(f for f in FACES if (int(m) >> f) & 1) for m in lines]
    pump_rules = {}
    for k in range(2 ** M):
        lam = tuple((k >> j) & 1 for j in range(M))
        pump_rules[lam] = tuple(RULES[f][int(table[k, f])] for f in FACES)
    return line_gated_ctl(DIM, S, pump_rules, name, f"learned by a genetic search, {M} lines",
                          ["# learned by examples/learn_table_policy.py (docs/learning.md)"])


def fitness(genome, robot, params, trials, seed):
    df = mhpsim.run(robot, from_text(ctl_text(genome)), params, trials=trials, seed=seed, threads=1)
    progress = np.clip(1.0 - df.final_distance.to_numpy() / params.distance, 0.0, 1.0)
    return float(df.success.mean() + 0.5 * progress.mean()), float(df.success.mean())


def crossover(rng, a, b):
    la = np.where(rng.random(len(a[0])) < 0.5, a[0], b[0])
    ta = np.where(rng.random(a[1].shape) < 0.5, a[1], b[1])
    return la, ta


def mutate(rng, g, rate):
    lines, table = g[0].copy(), g[1].copy()
    for j in range(len(lines)):
        if rng.random() < rate * len(FACES):
            lines[j] ^= 1 << int(rng.integers(len(FACES)))
            if lines[j] in (0, 2 ** len(FACES) - 1):
                lines[j] ^= 1 << int(rng.integers(len(FACES)))
    hit = rng.random(table.shape) < rate
    table[hit] = rng.integers(0, len(RULES[0]), size=int(hit.sum()))
    return lines, table


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--lines", type=int, default=2, choices=[1, 2])
    ap.add_argument("--population", type=int, default=24)
    ap.add_argument("--trials", type=int, default=12, help="training trials per genome and generation")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="learned.ctl")
    a = ap.parse_args(argv)
    rng = np.random.default_rng(a.seed)
    robot = mhpsim.box([10, 10, 10])
    params = mhpsim.Params()
    pop = [random_genome(rng, a.lines) for _ in range(a.population)]
    t0 = time.time()
    best, best_fit, gen, log = None, -1.0, 0, []
    while time.time() - t0 < 60 * a.minutes:
        seed = 1000 + gen                      # fresh training trials every generation, never seed 0
        scored = [(fitness(g, robot, params, a.trials, seed), g) for g in pop]
        scored.sort(key=lambda x: -x[0][0])
        (f, succ), g = scored[0]
        if best is None or f >= best_fit:
            best, best_fit = g, f
        log.append((gen, round(time.time() - t0, 1), f, succ))
        print(f"generation {gen}: best fitness {f:.3f} (success {succ:.2f}), {time.time() - t0:.0f} s", flush=True)
        elite = [g for _, g in scored[:2]]
        def pick():
            i, j = rng.integers(len(scored), size=2)
            return scored[min(i, j)][1]
        children = [mutate(rng, crossover(rng, pick(), pick()), 1.0 / 24) for _ in range(a.population - len(elite))]
        pop = elite + children
        gen += 1
    # re-score the last population's best on fresh trials (the running best may be a lucky draw)
    final = [(fitness(g, robot, params, 40, 900), g) for g in pop[:4] + [best]]
    final.sort(key=lambda x: -x[0][0])
    best = final[0][1]
    text = ctl_text(best)
    with open(a.out, "w") as fh:
        fh.write(text)
    held = mhpsim.run(robot, from_text(text), params, trials=100, seed=0)
    print(text)
    print(f"held-out (100 trials, seed 0): success {held.success.mean():.2f}, median time "
          f"{held[held.success].time.median():.1f} s; {gen} generations in {time.time() - t0:.0f} s -> {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
