# 2D-2SP: pose control in 2D with two shared power lines (M = 2).
# Typed from the paper, Section III-A.3, Eqs. (14)-(19).
# b1 ~b2: counter-clockwise rotation; b2: clockwise rotation; ~b1 ~b2: translation.
name: 2d-2sp
dim: 2
title: 2D, two shared power lines
equations: paper Eqs. (14)-(19)

b1 = d2 | d3                                # (14)
b2 = d4                                     # (15)

p1 = b1 ~b2 ~c1 ~c3 | b2 ~c1 ~c4                      # (16)
p2 = b1 ~b2 ~c2 ~c4 | b2 ~c2 ~c3 | ~b1 ~b2 ~c2        # (17)
p3 = b1 ~b2 ~c3 ~c2 | b2 ~c3 ~c1                      # (18)
p4 = b1 ~b2 ~c4 ~c1 | b2 ~c4 ~c2                      # (19)
