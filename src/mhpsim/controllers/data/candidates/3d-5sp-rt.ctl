# 3D-5SP candidate "rt": rotate first, translate only when aligned.
# Lines b_k = d_k, k = 2..6 (paper Section III-B.3; b1 omitted).  For a convex robot
# opposite faces never both see the goal (b3 b4 = b5 b6 = 0).
# Rotation commands, each a set of four robot edges whose pumps give a pure torque:
#   yaw +X3 (counter-clockwise, turns face 1 towards -X2): b3, or goal straight behind
#       (b2 alone) as the default direction;            pumps p1 c1'c3', p2 c2'c4', p3 c3'c2', p4 c4'c1'
#   yaw -X3 (clockwise, turns face 1 towards +X2): b4;  pumps p1 c1'c4', p2 c2'c3', p3 c3'c1', p4 c4'c2'
#   pitch +X2 (turns face 1 towards +X3): b6;           pumps p1 c1'c6', p2 c2'c5', p5 c5'c1', p6 c6'c2'
#   pitch -X2 (turns face 1 towards -X3): b5;           pumps p1 c1'c5', p2 c2'c6', p5 c5'c2', p6 c6'c1'
# Yaw and pitch act at once when the goal lies off both axes (corner states).
# Translation (face 2 pumps, towards face 1) only when no line is active.
name: 3d-5sp-rt
dim: 3
title: 3D, five shared power lines; rotate, then translate

b2 = d2
b3 = d3
b4 = d4
b5 = d5
b6 = d6

p1 = b3 ~c1 ~c3 | b2 ~b4 ~b5 ~b6 ~c1 ~c3 | b4 ~c1 ~c4 | b6 ~c1 ~c6 | b5 ~c1 ~c5
p2 = b3 ~c2 ~c4 | b2 ~b4 ~b5 ~b6 ~c2 ~c4 | b4 ~c2 ~c3 | b6 ~c2 ~c5 | b5 ~c2 ~c6 | ~b2 ~b3 ~b4 ~b5 ~b6 ~c2
p3 = b3 ~c3 ~c2 | b2 ~b4 ~b5 ~b6 ~c3 ~c2 | b4 ~c3 ~c1
p4 = b3 ~c4 ~c1 | b2 ~b4 ~b5 ~b6 ~c4 ~c1 | b4 ~c4 ~c2
p5 = b6 ~c5 ~c1 | b5 ~c5 ~c2
p6 = b6 ~c6 ~c2 | b5 ~c6 ~c1
