# learned by examples/learn_table_policy.py (docs/learning.md)
name: learned
dim: 3
title: learned by a genetic search, 2 lines

b1 = d5
b2 = d1 | d6

p1 = b1 ~b2 ~c1 ~c6 | b1 b2 ~c1 ~c5
p2 = ~b1 ~b2 ~c2 ~c6 | ~b1 b2 ~c2 | b1 ~b2 ~c2 ~c3 | b1 b2 ~c2 ~c6
p3 = ~b1 ~b2 ~c3 ~c5 | ~b1 b2 ~c3 ~c5 | b1 ~b2 ~c3 ~c6 | b1 b2 ~c3 ~c5
p4 = ~b1 ~b2 ~c4 ~c2 | ~b1 b2 ~c4 ~c6
p5 = ~b1 ~b2 ~c5 ~c4 | ~b1 b2 ~c5 ~c4 | b1 ~b2 ~c5 ~c2 | b1 b2 ~c5 ~c2
p6 = ~b1 b2 ~c6 ~c3 | b1 b2 ~c6 ~c3
