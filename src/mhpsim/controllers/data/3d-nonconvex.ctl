# 3D-nonconvex: 3D-5SP where the robot looks convex, 3D-0SP where it cannot be (docs/controllers.md
# "3D-nonconvex").  On a convex robot opposite faces never both see the goal, so opposite lines are
# never on together (b3 b4 = b5 b6 = 0).  On a non-convex robot they are whenever faces of both
# directions see the goal past the robot's own branches (measured: on tree-like polycubes b3..b6 are
# on in most steps), and then the aiming that makes 3D-5SP precise has no meaning: its lines report
# the goal on both sides.  The same holds over time: near a goal inside a concavity the yaw and pitch
# lines swap sides from one step to the next (the robot orbits the goal without touching it).  So:
#   m3..m6 = last step's b3..b6 (one state bit each; every module holds the same copy)
#   X = b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5     the lines contradict now or across one step
#   without X: 3D-5SP's commands, with a contradictory pair read as "aligned on that axis":
#     yaw+  Y+ = b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)     yaw-  Y- = b4 ~b3
#     pitch+ P+ = b6 ~b5                                        pitch- P- = b5 ~b6
#     translate T = ~b2 ~Y+ ~Y- ~P+ ~P-
#   with X: 3D-0SP's pump rules (paper Eqs. (20)-(25)), which read no line and never aim.
# Each pump below is  ~X (its 3D-5SP-style rule) | X (its 3D-0SP rule).  With the goal held still
# (the analysis's steady state) m = b, X reduces to its first two terms, and on a convex robot the
# controller is 3D-5SP; in motion a yaw or pitch line that swaps sides within one step (an overshoot
# across a narrow aligned band) hands that step to 3D-0SP's rules (tests/test_stateful.py).
# Column modules cannot turn the robot about the column's own axis: every pump's line of action meets
# it.  A module with K = ~c1 ~c2 ~c3 ~c4 (one module thick across X1 and X2, as every module of a
# 1 x 1 x n bar along X3) skips the yaw rules (about X3: its pumps there cancel exactly), and the
# column's end modules (~c5, ~c6) turn it about X1 instead, which moves the goal's X2 offset into X3,
# where pitch removes it:
#   R+ = b3 ~b5 | b4 b5   (about +X1: face 3 at the -X3 end, face 4 at the +X3 end)
#   R- = b4 ~b5 | b3 b5   (about -X1)
# and with the goal behind and inside both bands (b2 ~b3 ~b4 ~b5 ~b6) they pitch as for b6.  The same
# for a column along X2: K2 = ~c1 ~c2 ~c5 ~c6 skips the pitch rules (about X2), and its ends (~c3, ~c4)
# turn it about X1 with faces 5 and 6, moving the goal's X3 offset into X2, where yaw removes it:
#   R2+ = b5 ~b4 | b6 b4  (about +X1: face 5 at the +X2 end, face 6 at the -X2 end)
#   R2- = b6 ~b4 | b5 b4  (about -X1)
# (a column along X1 needs nothing: yaw and pitch both turn it through its ends).  On a robot without
# column modules (every box wider than one module across two axes) the controller is unchanged.
name: 3d-nonconvex
dim: 3
title: 3D, five lines, four state bits; 3D-0SP's rules while opposite lines contradict, column ends turn a 1 x 1 column (mhpsim design for non-convex robots)
equations: designed in docs/controllers.md "3D-nonconvex"

state: m3 m4 m5 m6
m3' = b3
m4' = b4
m5' = b5
m6' = b6

b2 = d2
b3 = d3
b4 = d4
b5 = d5
b6 = d6

p1 = ~(b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5) (~(~c1 ~c2 ~c3 ~c4) ((b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~c1 ~c3 | (b4 ~b3) ~c1 ~c4) | ~(~c1 ~c2 ~c5 ~c6) (((b6 ~b5) | (~c1 ~c2 ~c3 ~c4) (b2 ~b3 ~b4 ~b5 ~b6)) ~c1 ~c6 | (b5 ~b6) ~c1 ~c5)) | (b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5) (~c1 ~d1 | ~c1 ~c3 d3 | ~c1 ~c4 d4 | ~c1 ~c5 d5 | ~c1 ~c6 d6)
p2 = ~(b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5) (~(~c1 ~c2 ~c3 ~c4) ((b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~c2 ~c4 | (b4 ~b3) ~c2 ~c3) | ~(~c1 ~c2 ~c5 ~c6) (((b6 ~b5) | (~c1 ~c2 ~c3 ~c4) (b2 ~b3 ~b4 ~b5 ~b6)) ~c2 ~c5 | (b5 ~b6) ~c2 ~c6) | ~b2 ~(b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~(b4 ~b3) ~(b6 ~b5) ~(b5 ~b6) ~c2) | (b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5) (~c2 ~d2 | ~c2 ~c4 ~d4)
p3 = ~(b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5) (~(~c1 ~c2 ~c3 ~c4) ((b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~c3 ~c2 | (b4 ~b3) ~c3 ~c1) | (~c1 ~c2 ~c3 ~c4) ((b3 ~b5 | b4 b5) ~c5 | (b4 ~b5 | b3 b5) ~c6)) | (b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5) (~c3 ~d3 | ~c3 ~c2 d3)
p4 = ~(b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5) (~(~c1 ~c2 ~c3 ~c4) ((b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~c4 ~c1 | (b4 ~b3) ~c4 ~c2) | (~c1 ~c2 ~c3 ~c4) ((b3 ~b5 | b4 b5) ~c6 | (b4 ~b5 | b3 b5) ~c5)) | (b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5) (~c4 ~d4 | ~c4 ~c2 d4)
p5 = ~(b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5) (~(~c1 ~c2 ~c5 ~c6) ((b6 ~b5) ~c5 ~c1 | (b5 ~b6) ~c5 ~c2) | (~c1 ~c2 ~c5 ~c6) ((b5 ~b4 | b6 b4) ~c4 | (b6 ~b4 | b5 b4) ~c3)) | (b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5) (~c5 ~d5 | ~c5 ~c2 d5)
p6 = ~(b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5) (~(~c1 ~c2 ~c5 ~c6) ((b6 ~b5) ~c6 ~c2 | (b5 ~b6) ~c6 ~c1) | (~c1 ~c2 ~c5 ~c6) ((b5 ~b4 | b6 b4) ~c3 | (b6 ~b4 | b5 b4) ~c4)) | (b3 b4 | b5 b6 | b3 m4 | b4 m3 | b5 m6 | b6 m5) (~c6 ~d6 | ~c6 ~c2 d6)
