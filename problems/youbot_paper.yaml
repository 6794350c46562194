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
timing:                                # TOPP-RA retiming; limits default to the robot's
  velocity: [pi/2, pi/2, pi/2, pi/2, pi/2]   # [rad/s] (youBot URDF)
  acceleration: [2, 2, 2, 2, 2]              # [rad/s^2]
  torque: true                               # also limit torques by the arm's dynamics
  sample_period: 0.01                        # [s] between rows of trajectory.csv
