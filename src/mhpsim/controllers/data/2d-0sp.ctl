# 2D-0SP: pose control in 2D without a shared power line (M = 0).
# Typed from the paper, Section III-A.1, Eqs. (5)-(8).
# ~x is the paper's overbar, juxtaposition is AND, | is OR.
name: 2d-0sp
dim: 2
title: 2D, no shared power line
equations: paper Eqs. (5)-(8)

p1 = ~c1 ~d1 | ~c1 ~c3 d3 | ~c1 ~c4 d4      # (5)
p2 = ~c2 ~d2 | ~c2 ~c4 ~d4                  # (6)
p3 = ~c3 ~d3 | ~c3 ~c2 d3                   # (7)
p4 = ~c4 ~d4 | ~c4 ~c2 d4                   # (8)
