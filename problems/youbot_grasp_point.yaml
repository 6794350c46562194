# The paper's scenario as it happens on the robot: the camera gives the grasp point as a
# position, not a joint configuration. With all five joints active the planner also chooses the
# goal configuration that makes the end-effector path shortest.
name: youbot_grasp_point
description: Camera pose to a grasp point given as a position; the planner picks the goal configuration
robot: youbot
metric: arc_length
start: [0, pi/6, pi/3, pi/2, 0]                    # [rad]
goal:
  position: [0.290268, 0.051182, 0.254939]         # [m], p of the paper's goal
active: [1, 2, 3, 4, 5]                            # regularization defaults to 1e-4 (rank 3 < 5)
collocation:
  intervals: 50
timing: {}
