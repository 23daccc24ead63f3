# synthesized by mhpsim synthesize (docs/synthesis.md): lines {2,3,5}, {2,3,6}
# motions: 00 -> translate -X1; 01 -> rotate +X2; 10 -> rotate -X2; 11 -> rotate +X3
name: synth-3d-2l-092
dim: 3
title: synthesized, 2 lines

b1 = d2 | d3 | d5
b2 = d2 | d3 | d6

p1 = ~b1 b2 ~c1 ~c6 | b1 ~b2 ~c1 ~c5 | b1 b2 ~c1 ~c3
p2 = ~b1 ~b2 ~c2 | ~b1 b2 ~c2 ~c5 | b1 ~b2 ~c2 ~c6 | b1 b2 ~c2 ~c4
p3 = b1 b2 ~c3 ~c2
p4 = b1 b2 ~c4 ~c1
p5 = ~b1 b2 ~c5 ~c1 | b1 ~b2 ~c5 ~c2
p6 = ~b1 b2 ~c6 ~c2 | b1 ~b2 ~c6 ~c1
