# 3D-synth: the best controller found by `mhpsim synthesize --dim 3 --lines 2 --reversal --diagonal
# --own-goal --grid target --trials 100 --screen-trials 50 --confirm-trials 1000` (class
# synth-3d-2l-own-1419 of that run; docs/synthesis.md "Own goal sensors"): two lines, and pumps that
# read their module's own goal sensors as well as the lines and contact bits.  Up to swapping X2 and
# X3 it is 3D-5SP's behaviour pump for pump on boxes (tests/test_synthesis.py), with two lines where
# 3D-5SP has five: a module on face 3 or 4 tells which of the two from b1 = d3 | d4 and its own d3 or
# d4, likewise faces 5 and 6 from b2.  Issue #15's measure, the worst case over the paper's drag study
# c_d = 1.2^1..1.2^26 and distance study (2, 8, 32 body lengths), 100 trials per setting (seed 0):
# 100%; 1,000 held-out trials (seed 1) at the grid's extremes: 100%.  The previous 3d-synth (three
# lines, 94%) is docs/synthesis/synth-3d-3l-diagonal-105.ctl.
# synthesized by mhpsim synthesize --own-goal (docs/synthesis.md): lines {3,4}, {5,6}
# motions: --- -> rotate -X2 +X3; --0 -> rotate +X3; --+ -> rotate +X2 +X3; -0- -> rotate -X2; -00 -> translate -X1; -0+ -> rotate +X2; -+- -> rotate -X2 -X3; -+0 -> rotate -X3; -++ -> rotate +X2 -X3; 0-- -> rotate -X2 +X3; 0-0 -> rotate +X3; 0-+ -> rotate +X2 +X3; 00- -> rotate -X2; 00+ -> rotate +X2; 0+- -> rotate -X2 -X3; 0+0 -> rotate -X3; 0++ -> rotate +X2 -X3; +-- -> rotate -X2 +X3; +-0 -> rotate +X3; +-+ -> rotate +X2 +X3; +0- -> rotate -X2; +00 -> rotate -X2; +0+ -> rotate +X2; ++- -> rotate -X2 -X3; ++0 -> rotate -X3; +++ -> rotate +X2 -X3
name: 3d-synth
dim: 3
title: 3D, two lines, synthesized (mhpsim synthesize --reversal --diagonal --own-goal; the best on held-out trials)
equations: synthesized, docs/synthesis.md "Own goal sensors" and docs/controllers.md "3D-synth"

b1 = d3 | d4
b2 = d5 | d6

p1 = b1 d3 ~c1 ~c3 | b1 d4 ~c1 ~c4 | b2 d5 ~c1 ~c5 | b2 d6 ~c1 ~c6 | ~b1 ~b2 ~d1 ~d5 ~c1 ~c5
p2 = b1 b2 d2 ~d6 ~c2 ~c6 | b1 ~d3 ~c2 ~c3 | b1 ~d4 ~c2 ~c4 | b2 ~d2 ~d6 ~c2 ~c6 | b2 ~d5 ~c2 ~c5 | ~b1 d2 ~d6 ~c2 ~c6 | ~b1 ~b2 ~d2 ~c2
p3 = b1 d3 ~c2 ~c3 | b1 ~d3 ~c1 ~c3
p4 = b1 d4 ~c2 ~c4 | b1 ~d4 ~c1 ~c4
p5 = b2 d5 ~c2 ~c5 | b2 ~d5 ~c1 ~c5 | ~b1 ~b2 d2 ~d5 ~c2 ~c5
p6 = b1 b2 ~d1 ~d6 ~c1 ~c6 | b2 d1 ~d6 ~c1 ~c6 | b2 d6 ~c2 ~c6 | ~b1 ~d1 ~d6 ~c1 ~c6
