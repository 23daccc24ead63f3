name: nonconvex-diagonal
dim: 3
title: variant: 3D-0SP rules also in diagonal states (docs/controllers.md "3D-nonconvex")
equations: experiment

b2 = d2
b3 = d3
b4 = d4
b5 = d5
b6 = d6
p1 = ~(b3 b4 | b5 b6 | (b3 | b4) (b5 | b6)) ((b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~c1 ~c3 | b4 ~b3 ~c1 ~c4 | b6 ~b5 ~c1 ~c6 | b5 ~b6 ~c1 ~c5) | (b3 b4 | b5 b6 | (b3 | b4) (b5 | b6)) (~c1 ~d1 | ~c1 ~c3 d3 | ~c1 ~c4 d4 | ~c1 ~c5 d5 | ~c1 ~c6 d6)
p2 = ~(b3 b4 | b5 b6 | (b3 | b4) (b5 | b6)) ((b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~c2 ~c4 | b4 ~b3 ~c2 ~c3 | b6 ~b5 ~c2 ~c5 | b5 ~b6 ~c2 ~c6 | ~b2 ~(b3 ~b4) ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5) ~c2) | (b3 b4 | b5 b6 | (b3 | b4) (b5 | b6)) (~c2 ~d2 | ~c2 ~c4 ~d4)
p3 = ~(b3 b4 | b5 b6 | (b3 | b4) (b5 | b6)) ((b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~c3 ~c2 | b4 ~b3 ~c3 ~c1) | (b3 b4 | b5 b6 | (b3 | b4) (b5 | b6)) (~c3 ~d3 | ~c3 ~c2 d3)
p4 = ~(b3 b4 | b5 b6 | (b3 | b4) (b5 | b6)) ((b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~c4 ~c1 | b4 ~b3 ~c4 ~c2) | (b3 b4 | b5 b6 | (b3 | b4) (b5 | b6)) (~c4 ~d4 | ~c4 ~c2 d4)
p5 = ~(b3 b4 | b5 b6 | (b3 | b4) (b5 | b6)) (b6 ~b5 ~c5 ~c1 | b5 ~b6 ~c5 ~c2) | (b3 b4 | b5 b6 | (b3 | b4) (b5 | b6)) (~c5 ~d5 | ~c5 ~c2 d5)
p6 = ~(b3 b4 | b5 b6 | (b3 | b4) (b5 | b6)) (b6 ~b5 ~c6 ~c2 | b5 ~b6 ~c6 ~c1) | (b3 b4 | b5 b6 | (b3 | b4) (b5 | b6)) (~c6 ~d6 | ~c6 ~c2 d6)
