# 2D-1SP: pose control in 2D with one shared power line (M = 1).
# Typed from the paper, Section III-A.2, Eqs. (9)-(13).
# b1 = 1: rotate counter-clockwise with the four corner pumps; b1 = 0: translate.
name: 2d-1sp
dim: 2
title: 2D, one shared power line
equations: paper Eqs. (9)-(13)

b1 = d2 | d3 | d4                           # (9)

p1 = b1 ~c1 ~c3                             # (10)
p2 = b1 ~c2 ~c4 | ~b1 ~c2                   # (11)
p3 = b1 ~c3 ~c2                             # (12)
p4 = b1 ~c4 ~c1                             # (13)
