# The straight line between these poses leaves joint 2's limits, so the shortest path leaves the
# line; without collocation.passages the planned path passes 0.6 mm from the joint-1 axis while
# joint 1 turns by 3.4 rad, and refining it gains little (mesh.stopped "singular"). The limit it
# approximates turns joint 1 in place on the axis: with passages true geoplan plans both halves to
# the axis point (joint 1 free there) and moves the point along the axis to the shortest sum,
# here the last point the folded arm reaches: 3.8e-4 shorter than the path past the axis.
name: youbot_past_the_axis
description: Joint-limit-active motion past the joint-1 axis, planned as its limit turning in place on it
robot: youbot
metric: arc_length
start: [1.6772, -1.0103, 1.6289, pi/2, 0]    # [rad]
goal: [-1.7223, 1.0805, 0.1532, pi/2, 0]     # [rad]
active: [1, 2, 3]
collocation:
  intervals: 50
  passages: true
timing:
  torque: true
