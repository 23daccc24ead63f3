# 3D-2SP: pose control in 3D with two shared power lines (M = 2).
# Typed from the paper, Section III-B.2, Eqs. (26)-(33).
# b1 ~b2: rotate about X3; ~b1 b2: rotate about X2; b1 b2: rotate about X1;
# ~b1 ~b2: translate (only the face opposite the preferred face pumps).
name: 3d-2sp
dim: 3
title: 3D, two shared power lines
equations: paper Eqs. (26)-(33)

b1 = d2 | d3 | d4                                        # (26)
b2 = d5 | d6                                             # (27)

p1 = b1 ~b2 ~c1 ~c3 | ~b1 b2 ~c1 ~c6                     # (28)
p2 = b1 ~b2 ~c2 ~c4 | ~b1 b2 ~c2 ~c5 | ~b1 ~b2 ~c2       # (29)
p3 = b1 ~b2 ~c3 ~c2 | b1 b2 ~c3 ~c5                      # (30)
p4 = b1 ~b2 ~c4 ~c1 | b1 b2 ~c4 ~c6                      # (31)
p5 = ~b1 b2 ~c5 ~c1 | b1 b2 ~c5 ~c4                      # (32)
p6 = ~b1 b2 ~c6 ~c2 | b1 b2 ~c6 ~c3                      # (33)
