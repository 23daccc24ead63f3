# 3D-synth: the best controller found by `mhpsim synthesize --dim 3 --lines 2` (class synth-3d-2l-050),
# by the issue's measure: the worst-case success over drag c_d = 1.2^1..1.2^26 and distances 2, 8, 32
# body lengths, 100 trials per setting (scripts/synth_targets.py): 40%, against 3D-2SP's 0% and the
# target of 95% (not met). docs/synthesis.md.
# synthesized by mhpsim synthesize (docs/synthesis.md): lines {3,4,5}, {2,3,4,6}
# motions: 00 -> translate -X1; 01 -> rotate +X2; 10 -> rotate -X2; 11 -> rotate -X1
name: 3d-synth
dim: 3
title: 3D, two lines, synthesized (mhpsim synthesize; the best by worst-case success)
equations: synthesized, docs/synthesis.md and docs/controllers.md "3D-synth"

b1 = d3 | d4 | d5
b2 = d2 | d3 | d4 | d6

p1 = ~b1 b2 ~c1 ~c6 | b1 ~b2 ~c1 ~c5
p2 = ~b1 ~b2 ~c2 | ~b1 b2 ~c2 ~c5 | b1 ~b2 ~c2 ~c6
p3 = b1 b2 ~c3 ~c6
p4 = b1 b2 ~c4 ~c5
p5 = ~b1 b2 ~c5 ~c1 | b1 ~b2 ~c5 ~c2 | b1 b2 ~c5 ~c3
p6 = ~b1 b2 ~c6 ~c2 | b1 ~b2 ~c6 ~c1 | b1 b2 ~c6 ~c4
