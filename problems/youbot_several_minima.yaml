# Elbow from one side to the other with the straight line out of the joint limits: the energy
# has several local minima, and the multi-start (joint-linear and six via-point guesses) keeps
# the shortest. summary.json lists every start with its length (and, for a start whose coarse
# solution an earlier one reached, which: same_as).
name: youbot_several_minima
description: Joint-limit-active elbow flip with several local minima; multi-start keeps the shortest
robot: youbot
metric: arc_length
start: [-1.8924, 0.0598, 1.2967, pi/2, 0]    # [rad]
goal: [-2.467, -0.1436, -1.6144, pi/2, 0]    # [rad]
active: [1, 2, 3]
collocation:
  intervals: 50
timing: {}
