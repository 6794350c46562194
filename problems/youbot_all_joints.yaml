# The paper's example with all five joints in the metric (its future work). G = Jp^T Jp is then
# singular everywhere (rank 3, eq. 16); the default regularisation 1e-4 picks, among the shortest
# end-effector paths, the one with the least joint motion.
name: youbot_all_joints
description: The paper's example with all five joints planned (singular metric, regularised)
robot: youbot
metric: arc_length
start: [0, pi/6, pi/3, pi/2, 0]        # [rad]
goal: [pi/18, pi/12, pi/18, pi/2, 0]   # [rad]
active: [1, 2, 3, 4, 5]
collocation:
  intervals: 50
