# The example of Zhang & Zhou, Sec. IV: from the camera-ready pose to a grasp pose.
# Joint 4 is held at pi/2 as in the paper; joints 1-3 are planned by the arc-length metric.
name: youbot_paper
description: Camera-ready pose to grasp pose (Zhang & Zhou, Sec. IV)
robot: youbot                          # built-in model (Table I)
metric: arc_length                     # G = Jp^T Jp: end-effector path length
start: [0, pi/6, pi/3, pi/2, 0]        # full configuration [rad]
goal: [pi/18, pi/12, pi/18, pi/2, 0]   # full configuration [rad]
active: [1, 2, 3]                      # joints the metric plans, numbered 1..n as in the paper
collocation:
  intervals: 50
