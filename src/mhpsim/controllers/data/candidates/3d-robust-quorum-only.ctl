# ablation of 3d-robust (docs/controllers.md "3D-robust"): quorum lines over unfiltered outer-face sensors
dim: 3
name: 3d-robust-quorum-only
quorum: b2 0.01, b3 0.01, b4 0.01, b5 0.01, b6 0.01
b2 = d2 ~c2
b3 = d3 ~c3
b4 = d4 ~c4
b5 = d5 ~c5
b6 = d6 ~c6
p1 = b3 ~c1 ~c3 | b2 ~b4 ~b5 ~b6 ~c1 ~c3 | b4 ~c1 ~c4 | b6 ~c1 ~c6 | b5 ~c1 ~c5
p2 = b3 ~c2 ~c4 | b2 ~b4 ~b5 ~b6 ~c2 ~c4 | b4 ~c2 ~c3 | b6 ~c2 ~c5 | b5 ~c2 ~c6 | ~b2 ~b3 ~b4 ~b5 ~b6 ~c2
p3 = b3 ~c3 ~c2 | b2 ~b4 ~b5 ~b6 ~c3 ~c2 | b4 ~c3 ~c1
p4 = b3 ~c4 ~c1 | b2 ~b4 ~b5 ~b6 ~c4 ~c1 | b4 ~c4 ~c2
p5 = b6 ~c5 ~c1 | b5 ~c5 ~c2
p6 = b6 ~c6 ~c2 | b5 ~c6 ~c1
