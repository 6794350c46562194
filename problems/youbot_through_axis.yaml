# The straight line between these poses passes through the joint-1 axis, where the arc-length
# metric is singular (g11 = H^2 = 0, H the tool's distance from the axis). The goal is on the far
# side with joint 1 turned by -pi, so no smooth path follows the line: the shortest motion goes
# along the line to the axis point (0, 0, 0.42) m, stops there while joint 1 turns by -pi in
# place, and goes on. geoplan plans that passage (summary.json's "passages") and times it at
# rest where the path turns; the paper's ODE shooting cannot follow it and reports its failure.
# The same line with joint 2's limit in the way: youbot_axis_out_of_reach.yaml.
name: youbot_through_axis
description: Straight line through the joint-1 axis, joint 1 turning in place on it
robot: youbot
metric: arc_length
start: [0.4, -0.399079, 0.278811, pi/2, 0]          # end-effector at (0.1289, 0.0545, 0.378) m
goal: [0.4 - pi, -0.007255, -0.517091, pi/2, 0]     # end-effector at (-0.1105, -0.0467, 0.456) m
active: [1, 2, 3]
collocation:
  intervals: 50
timing:
  torque: true
