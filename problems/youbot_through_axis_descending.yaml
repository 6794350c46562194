# A second straight line through the joint-1 axis, with other poses: descending from
# z = 0.49 m to 0.386 m, the wrist (joint 4) at 1 rad, joint 1 turning by +pi in place at
# (0, 0, 0.45) m.
name: youbot_through_axis_descending
description: A descending straight line through the joint-1 axis, joint 1 turning by +pi on it
robot: youbot
metric: arc_length
start: [-1, -0.370464, 0.266133, 1, 0]              # end-effector at (0.0540, -0.0841, 0.490) m
goal: [pi - 1, -0.628818, 0.935353, 1, 0]           # end-effector at (-0.0864, 0.1346, 0.386) m
active: [1, 2, 3]
collocation:
  intervals: 50
timing:
  torque: true
