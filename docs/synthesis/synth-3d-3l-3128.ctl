# synthesized by mhpsim synthesize (docs/synthesis.md): lines {2,3,5,6}, {4,6}, {3,6}
# motions: 000 -> translate -X1; 010 -> rotate -X3; 100 -> rotate -X2; 101 -> rotate +X3; 110 -> rotate -X3; 111 -> rotate +X2
name: synth-3d-3l-3128
dim: 3
title: synthesized, 3 lines

b1 = d2 | d3 | d5 | d6
b2 = d4 | d6
b3 = d3 | d6

p1 = ~b1 b2 ~b3 ~c1 ~c4 | b1 ~b2 ~b3 ~c1 ~c5 | b1 ~b2 b3 ~c1 ~c3 | b1 b2 ~b3 ~c1 ~c4 | b1 b2 b3 ~c1 ~c6
p2 = ~b1 ~b2 ~b3 ~c2 | ~b1 b2 ~b3 ~c2 ~c3 | b1 ~b2 ~b3 ~c2 ~c6 | b1 ~b2 b3 ~c2 ~c4 | b1 b2 ~b3 ~c2 ~c3 | b1 b2 b3 ~c2 ~c5
p3 = ~b1 b2 ~b3 ~c3 ~c1 | b1 ~b2 b3 ~c3 ~c2 | b1 b2 ~b3 ~c3 ~c1
p4 = ~b1 b2 ~b3 ~c4 ~c2 | b1 ~b2 b3 ~c4 ~c1 | b1 b2 ~b3 ~c4 ~c2
p5 = b1 ~b2 ~b3 ~c5 ~c2 | b1 b2 b3 ~c5 ~c1
p6 = b1 ~b2 ~b3 ~c6 ~c1 | b1 b2 b3 ~c6 ~c2
