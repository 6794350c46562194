# Franka Emika Panda from its URDF (problems/robots/panda.urdf, franka_description): seven joints,
# all planned by the arc-length metric, which has rank 3 here. The regularisation eps |q'|^2
# makes the plan unique (of the paths of least end-effector length, the one of least joint
# motion, in the limit eps -> 0); the straight line is reached. Timing under the URDF's velocity
# and effort limits and Franka's published joint acceleration limits.
name: panda
description: Panda (URDF, 7 joints) by arc length from the ready pose; the straight line, torque-limited timing
robot:
  urdf: robots/panda.urdf
  tip: panda_hand_tcp
  acceleration_limit: [15, 7.5, 10, 12.5, 15, 20, 20]   # [rad/s^2], Franka's data sheet
metric: arc_length
start: [0, -pi/4, 0, -3*pi/4, 0, pi/2, pi/4]       # [rad], the "ready" pose
goal: [0.8, -0.3, -0.4, -2.0, 0.3, 1.9, 0.6]       # [rad]
active: [1, 2, 3, 4, 5, 6, 7]
# The paper's ODE shooting needs G invertible: regularised by eps 1e-6 on a rank-3 metric of 7
# joints, it gives up after 4000 steps here, so only the joint-space straight line is compared.
compare: [joint_linear]
collocation:
  intervals: 50
timing:
  torque: true                                     # the URDF's efforts: 87 N m (joints 1-4), 12 N m
