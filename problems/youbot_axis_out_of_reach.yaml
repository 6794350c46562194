# The straight line between these poses passes through the joint-1 axis, where the arc-length
# metric is singular (g11 = H^2 = 0) and joint 1 would have to turn by pi in no time. On the
# start's inverse-kinematics branch it also needs joint 2 at -2.0 rad on the axis, below its
# limit of -1.13 rad: no straight-line motion exists here, and the geodesic rides joint 2's limit
# and stays 7.7 cm from the axis (1.175 times the line). The paper's ODE shooting cannot follow
# it and reports its failure.
name: youbot_axis_out_of_reach
description: A straight line through the joint-1 axis that joint 2 cannot follow; the geodesic rides its limit
robot: youbot
metric: arc_length
start: [0.321751, -0.686554, 1.22106, pi/2, 0]          # end-effector at (0.15, 0.05, 0.20) m
goal: [0.321751 - pi, -0.644753, 0.998523, pi/2, 0]     # end-effector at (-0.15, -0.05, 0.25) m
active: [1, 2, 3]
collocation:
  intervals: 50
