# The third 3D-synth (registered as 3d-synth 2026-12-17 .. 2026-12-24; docs/synthesis.md "Diagonal turns"):
# the best controller found by `mhpsim synthesize --dim 3 --lines 3 --reversal --diagonal
# --max-path 6 --grid target --trials 100 --screen-trials 50 --confirm-trials 1000` (class synth-3d-3l-105
# of that run; docs/synthesis.md "Diagonal turns"): three lines, pure and two-axis turns (rows of two
# edges per face). Issue #15's measure, the worst case over the paper's drag study c_d = 1.2^1..1.2^26
# and distance study (2, 8, 32 body lengths), 100 trials per setting (seed 0): 94% (at c_d = 1.2^26,
# timeouts; 100% everywhere else); on held-out trials 94.9% there (1,000, seed 1) and 94.6% (2,000,
# seed 7) -- short of the 95% target. The pure-turn predecessor (90%) is
# docs/synthesis/synth-3d-3l-3128.ctl; the two-line one (40%) docs/synthesis/synth-3d-2l-050.ctl.
name: synth-3d-3l-105
dim: 3
title: 3D, three lines, synthesized (mhpsim synthesize --reversal --diagonal; the best on held-out trials)
equations: synthesized, docs/synthesis.md "Diagonal turns" and docs/controllers.md "3D-synth"
# synthesized by mhpsim synthesize (docs/synthesis.md): lines {2,5}, {3,6}, {4,6}
# motions: 000 -> translate -X1; 001 -> rotate -X3; 010 -> rotate +X3; 011 -> rotate +X2; 100 -> rotate -X2; 101 -> rotate -X2 -X3; 110 -> rotate -X2 +X3; 111 -> rotate +X2

b1 = d2 | d5
b2 = d3 | d6
b3 = d4 | d6

p1 = ~b1 ~b2 b3 ~c1 ~c4 | ~b1 b2 ~b3 ~c1 ~c3 | ~b1 b2 b3 ~c1 ~c6 | b1 ~b2 ~b3 ~c1 ~c5 | b1 ~b2 b3 ~c1 ~c4 | b1 ~b2 b3 ~c1 ~c5 | b1 b2 ~b3 ~c1 ~c3 | b1 b2 ~b3 ~c1 ~c5 | b1 b2 b3 ~c1 ~c6
p2 = ~b1 ~b2 ~b3 ~c2 | ~b1 ~b2 b3 ~c2 ~c3 | ~b1 b2 ~b3 ~c2 ~c4 | ~b1 b2 b3 ~c2 ~c5 | b1 ~b2 ~b3 ~c2 ~c6 | b1 ~b2 b3 ~c2 ~c3 | b1 ~b2 b3 ~c2 ~c6 | b1 b2 ~b3 ~c2 ~c4 | b1 b2 ~b3 ~c2 ~c6 | b1 b2 b3 ~c2 ~c5
p3 = ~b1 ~b2 b3 ~c3 ~c1 | ~b1 b2 ~b3 ~c3 ~c2 | b1 ~b2 b3 ~c3 ~c1 | b1 b2 ~b3 ~c3 ~c2
p4 = ~b1 ~b2 b3 ~c4 ~c2 | ~b1 b2 ~b3 ~c4 ~c1 | b1 ~b2 b3 ~c4 ~c2 | b1 b2 ~b3 ~c4 ~c1
p5 = ~b1 b2 b3 ~c5 ~c1 | b1 ~b2 ~b3 ~c5 ~c2 | b1 ~b2 b3 ~c5 ~c2 | b1 b2 ~b3 ~c5 ~c2 | b1 b2 b3 ~c5 ~c1
p6 = ~b1 b2 b3 ~c6 ~c2 | b1 ~b2 ~b3 ~c6 ~c1 | b1 ~b2 b3 ~c6 ~c1 | b1 b2 ~b3 ~c6 ~c1 | b1 b2 b3 ~c6 ~c2
