# A planar 3R arm from a robot file: its end-effector moves in the plane z = 0, so the arc-length
# metric has rank 2 on three joints (redundant): regularised, then polished to 1e-8.
name: planar3r
description: Planar 3R arm (robot file), redundant in the plane; the straight line
robot: robots/planar3r.yaml            # relative to this file
metric: arc_length
start: [0.3, 0.6, 0.9]                 # [rad]
goal: [-0.4, 1.2, 0.5]                 # [rad]
active: [1, 2, 3]
collocation:
  intervals: 50
timing: {}
