dim: 2
b1 = b1 | d1
p1 = b1
p2 = c1
p3 = c1
p4 = c1
