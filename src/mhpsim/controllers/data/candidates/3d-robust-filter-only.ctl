# ablation of 3d-robust (docs/controllers.md "3D-robust"): the filter and outer faces, wired-OR lines
dim: 3
name: 3d-robust-filter-only

b2 = vote(d2, 4, 4) ~c2
b3 = vote(d3, 4, 4) ~c3
b4 = vote(d4, 4, 4) ~c4
b5 = vote(d5, 4, 4) ~c5
b6 = vote(d6, 4, 4) ~c6
p1 = b3 ~c1 ~c3 | b2 ~b4 ~b5 ~b6 ~c1 ~c3 | b4 ~c1 ~c4 | b6 ~c1 ~c6 | b5 ~c1 ~c5
p2 = b3 ~c2 ~c4 | b2 ~b4 ~b5 ~b6 ~c2 ~c4 | b4 ~c2 ~c3 | b6 ~c2 ~c5 | b5 ~c2 ~c6 | ~b2 ~b3 ~b4 ~b5 ~b6 ~c2
p3 = b3 ~c3 ~c2 | b2 ~b4 ~b5 ~b6 ~c3 ~c2 | b4 ~c3 ~c1
p4 = b3 ~c4 ~c1 | b2 ~b4 ~b5 ~b6 ~c4 ~c1 | b4 ~c4 ~c2
p5 = b6 ~c5 ~c1 | b5 ~c5 ~c2
p6 = b6 ~c6 ~c2 | b5 ~c6 ~c1
