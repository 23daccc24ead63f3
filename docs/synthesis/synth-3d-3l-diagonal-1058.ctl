# synthesized by mhpsim synthesize (docs/synthesis.md): lines {3}, {2,4,5}, {4,6}
# motions: 000 -> translate -X1; 001 -> rotate +X2; 010 -> rotate -X2; 011 -> rotate -X3; 100 -> rotate +X3; 101 -> rotate +X2 +X3; 110 -> rotate -X1 -X2; 111 -> rotate +X3
name: synth-3d-3l-diagonal-1058
dim: 3
title: synthesized, 3 lines

b1 = d3
b2 = d2 | d4 | d5
b3 = d4 | d6

p1 = ~b1 ~b2 b3 ~c1 ~c6 | ~b1 b2 ~b3 ~c1 ~c5 | ~b1 b2 b3 ~c1 ~c4 | b1 ~b2 ~b3 ~c1 ~c3 | b1 ~b2 b3 ~c1 ~c3 | b1 ~b2 b3 ~c1 ~c6 | b1 b2 ~b3 ~c1 ~c5 | b1 b2 b3 ~c1 ~c3
p2 = ~b1 ~b2 ~b3 ~c2 | ~b1 ~b2 b3 ~c2 ~c5 | ~b1 b2 ~b3 ~c2 ~c6 | ~b1 b2 b3 ~c2 ~c3 | b1 ~b2 ~b3 ~c2 ~c4 | b1 ~b2 b3 ~c2 ~c4 | b1 ~b2 b3 ~c2 ~c5 | b1 b2 ~b3 ~c2 ~c6 | b1 b2 b3 ~c2 ~c4
p3 = ~b1 b2 b3 ~c3 ~c1 | b1 ~b2 ~b3 ~c3 ~c2 | b1 ~b2 b3 ~c3 ~c2 | b1 b2 ~b3 ~c3 ~c6 | b1 b2 b3 ~c3 ~c2
p4 = ~b1 b2 b3 ~c4 ~c2 | b1 ~b2 ~b3 ~c4 ~c1 | b1 ~b2 b3 ~c4 ~c1 | b1 b2 ~b3 ~c4 ~c5 | b1 b2 b3 ~c4 ~c1
p5 = ~b1 ~b2 b3 ~c5 ~c1 | ~b1 b2 ~b3 ~c5 ~c2 | b1 ~b2 b3 ~c5 ~c1 | b1 b2 ~b3 ~c5 ~c2 | b1 b2 ~b3 ~c5 ~c3
p6 = ~b1 ~b2 b3 ~c6 ~c2 | ~b1 b2 ~b3 ~c6 ~c1 | b1 ~b2 b3 ~c6 ~c2 | b1 b2 ~b3 ~c6 ~c1 | b1 b2 ~b3 ~c6 ~c4
