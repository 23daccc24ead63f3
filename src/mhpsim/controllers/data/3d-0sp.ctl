# 3D-0SP: pose control in 3D without a shared power line (M = 0).
# Typed from the paper, Section III-B.1, Eqs. (20)-(25).
# Occluded external faces pump (translation towards the goal); modules on the
# robot's edges add clockwise / counter-clockwise rotation about X2 and X3.
name: 3d-0sp
dim: 3
title: 3D, no shared power line
equations: paper Eqs. (20)-(25)

p1 = ~c1 ~d1 | ~c1 ~c3 d3 | ~c1 ~c4 d4 | ~c1 ~c5 d5 | ~c1 ~c6 d6    # (20)
p2 = ~c2 ~d2 | ~c2 ~c4 ~d4                                          # (21)
p3 = ~c3 ~d3 | ~c3 ~c2 d3                                           # (22)
p4 = ~c4 ~d4 | ~c4 ~c2 d4                                           # (23)
p5 = ~c5 ~d5 | ~c5 ~c2 d5                                           # (24)
p6 = ~c6 ~d6 | ~c6 ~c2 d6                                           # (25)
