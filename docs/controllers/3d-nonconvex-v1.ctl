# The first 3D-nonconvex (2026-12-16, replaced the same day; docs/controllers.md "3D-nonconvex", "The first design").
# 3D-nonconvex: 3D-5SP made consistent for non-convex robots (docs/controllers.md "3D-nonconvex").
# On a convex robot opposite faces never both see the goal (b3 b4 = b5 b6 = 0) and this controller
# is 3D-5SP exactly.  On a non-convex robot they can: branches whose faces point both ways see a goal
# that lies near the plane between the two directions (measured: on tree-like polycubes b3..b6 are on
# most of the time).  3D-5SP then fires both yaw (or both pitch) commands at once: their torques
# cancel, their face-1 pumps push away from the goal, and translation (which needs every line off)
# never starts.  Here a contradictory pair is read as "aligned on that axis": the effective commands
#   yaw+  Y+ = b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)     yaw-  Y- = b4 ~b3
#   pitch+ P+ = b6 ~b5                                        pitch- P- = b5 ~b6
#   translate T = ~b2 ~Y+ ~Y- ~P+ ~P-
# replace 3D-5SP's b3, b4, b6, b5 and its "no line active" (written out below).
name: 3d-nonconvex-v1
dim: 3
title: 3D, five lines; opposite lines cancel (mhpsim design for non-convex robots)
equations: designed in docs/controllers.md "3D-nonconvex"

b2 = d2
b3 = d3
b4 = d4
b5 = d5
b6 = d6

p1 = (b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~c1 ~c3 | b4 ~b3 ~c1 ~c4 | b6 ~b5 ~c1 ~c6 | b5 ~b6 ~c1 ~c5
p2 = (b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~c2 ~c4 | b4 ~b3 ~c2 ~c3 | b6 ~b5 ~c2 ~c5 | b5 ~b6 ~c2 ~c6 | ~b2 ~(b3 ~b4) ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5) ~c2
p3 = (b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~c3 ~c2 | b4 ~b3 ~c3 ~c1
p4 = (b3 ~b4 | b2 ~(b4 ~b3) ~(b5 ~b6) ~(b6 ~b5)) ~c4 ~c1 | b4 ~b3 ~c4 ~c2
p5 = b6 ~b5 ~c5 ~c1 | b5 ~b6 ~c5 ~c2
p6 = b6 ~b5 ~c6 ~c2 | b5 ~b6 ~c6 ~c1
