# synthesized by mhpsim synthesize (docs/synthesis.md): lines {3,4}, {2,5,6}
# motions: 00 -> translate -X1; 01 -> rotate -X2; 10 -> rotate -X3; 11 -> rotate -X1
name: synth-3d-2l-038
dim: 3
title: synthesized, 2 lines

b1 = d3 | d4
b2 = d2 | d5 | d6

p1 = ~b1 b2 ~c1 ~c5 | b1 ~b2 ~c1 ~c4
p2 = ~b1 ~b2 ~c2 | ~b1 b2 ~c2 ~c6 | b1 ~b2 ~c2 ~c3
p3 = b1 ~b2 ~c3 ~c1 | b1 b2 ~c3 ~c6
p4 = b1 ~b2 ~c4 ~c2 | b1 b2 ~c4 ~c5
p5 = ~b1 b2 ~c5 ~c2 | b1 b2 ~c5 ~c3
p6 = ~b1 b2 ~c6 ~c1 | b1 b2 ~c6 ~c4
