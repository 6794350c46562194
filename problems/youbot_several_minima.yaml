# From the arm folded down over one side to leaning back over the other, with the straight line
# out of the joint limits: the shortest paths lean joint 2 against its lower limit and pass the
# tool within 0.1 mm of the joint-1 axis. The energy has two local minima (0.761 and 0.751 m);
# the joint-linear guess reaches the longer one, and the multi-start (joint-linear and six
# via-point guesses) keeps the shorter. summary.json lists every start with its length (and,
# for a start whose coarse solution an earlier one reached, which: same_as).
name: youbot_several_minima
description: Joint-limit-active motion past the joint-1 axis with two local minima; multi-start keeps the shorter
robot: youbot
metric: arc_length
start: [1.1739, 0.1285, -2.0855, pi/2, 0]    # [rad]
goal: [0.0179, 1.1597, -0.325, pi/2, 0]      # [rad]
active: [1, 2, 3]
collocation:
  intervals: 50
timing: {}
