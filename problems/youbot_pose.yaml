# Full-pose metric: the gripper frame's travel, G = J^T diag(w^2 I, I) J with the body Jacobian.
# The goal also turns the wrist (joint 4) and the gripper (joint 5): the geodesic trades a little
# end-effector length for less gripper rotation.
name: youbot_pose
description: Full-pose metric (translation and rotation, w = 0.1 m/rad) with wrist and gripper turning
robot: youbot
metric: pose
rotation_weight: 0.1                   # [m/rad]: 1 rad of gripper rotation weighs as 0.1 m of travel
start: [0, pi/6, pi/3, pi/2, 0]        # [rad]
goal: [pi/18, pi/12, pi/18, 1.2, 0.8]  # [rad]
active: [1, 2, 3, 4, 5]
collocation:
  intervals: 50
timing: {}
compare: [shooting, shooting_from_collocation, joint_linear]  # the paper's shooting fails here: check collocation too
