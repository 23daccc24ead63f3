# 3D-synth: the best controller found by `mhpsim synthesize --dim 3 --lines 3 --reversal --grid target`
# (class synth-3d-3l-3128; docs/synthesis.md), by issue #15's measure: the worst-case success over
# the paper's drag study c_d = 1.2^1..1.2^26 and distance study (2, 8, 32 body lengths), 100 trials
# per setting: 90% (at c_d = 1.2^26, timeouts; 100% everywhere else), against 3D-2SP's 0% and the
# target of 95% (not met; no controller of the searched space reaches it: docs/synthesis.md).
# The previous 3d-synth (two lines, 40%) is docs/synthesis/synth-3d-2l-050.ctl.
# synthesized by mhpsim synthesize (docs/synthesis.md): lines {2,3,5,6}, {4,6}, {3,6}
# motions: 000 -> translate -X1; 010 -> rotate -X3; 100 -> rotate -X2; 101 -> rotate +X3; 110 -> rotate -X3; 111 -> rotate +X2
name: 3d-synth
dim: 3
title: 3D, three lines, synthesized (mhpsim synthesize --reversal; the best by worst-case success)
equations: synthesized, docs/synthesis.md and docs/controllers.md "3D-synth"

b1 = d2 | d3 | d5 | d6
b2 = d4 | d6
b3 = d3 | d6

p1 = ~b1 b2 ~b3 ~c1 ~c4 | b1 ~b2 ~b3 ~c1 ~c5 | b1 ~b2 b3 ~c1 ~c3 | b1 b2 ~b3 ~c1 ~c4 | b1 b2 b3 ~c1 ~c6
p2 = ~b1 ~b2 ~b3 ~c2 | ~b1 b2 ~b3 ~c2 ~c3 | b1 ~b2 ~b3 ~c2 ~c6 | b1 ~b2 b3 ~c2 ~c4 | b1 b2 ~b3 ~c2 ~c3 | b1 b2 b3 ~c2 ~c5
p3 = ~b1 b2 ~b3 ~c3 ~c1 | b1 ~b2 b3 ~c3 ~c2 | b1 b2 ~b3 ~c3 ~c1
p4 = ~b1 b2 ~b3 ~c4 ~c2 | b1 ~b2 b3 ~c4 ~c1 | b1 b2 ~b3 ~c4 ~c2
p5 = b1 ~b2 ~b3 ~c5 ~c2 | b1 b2 b3 ~c5 ~c1
p6 = b1 ~b2 ~b3 ~c6 ~c1 | b1 b2 b3 ~c6 ~c2
