# A UR5 (robot file from Lynch & Park, Modern Robotics, Example 4.5), planned paper-style: joints
# 1-3 by the arc-length metric with the wrist held.
name: ur5
description: UR5 (robot file), joints 1-3 with the wrist held; the straight line
robot: robots/ur5.yaml
metric: arc_length
start: [0, -1.2, 1.5, -1.9, -1.57, 0]   # [rad]
goal: [0.6, -1.0, 1.0, -1.9, -1.57, 0]  # [rad]
active: [1, 2, 3]
collocation:
  intervals: 50
timing: {}
