# 3D-robust: pose control that survives sensor noise (the paper's Section V-E proposal), designed
# for mhpsim (docs/controllers.md "3D-robust": reasoning, ablations, measurements).
# The pumps are 3D-5SP's (rotate towards the goal about X2 and X3, translate when aligned);
# what changes is how a line is formed:
#   1. only a module whose face k is an outer face drives line b_k (~c_k): a joined face's
#      goal sensor can never see the goal, so its readings are pure noise;
#   2. a module drives b_k only when its face-k goal sensor read 1 at each of the last 4
#      steps (vote(d_k, 4, 4): a shift register of 3 state bits per sensor, 15 in all);
#   3. each line is a quorum line: it reads on only when at least 1% of the robot's modules
#      drive it (10 of a 10x10x10 robot, whose faces hold 100 modules each).
# A false goal reading must then persist for 4 steps in 10 modules of one face at once.
name: 3d-robust
dim: 3
title: 3D, five quorum lines over filtered goal sensors (mhpsim design)
equations: designed in docs/controllers.md "3D-robust"

quorum: b2 0.01, b3 0.01, b4 0.01, b5 0.01, b6 0.01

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
