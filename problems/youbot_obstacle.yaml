# A sphere on the paper example's straight line: every link of the arm, covered by spheres of
# 0.04 m, must keep clear of it, and of the floor, on the whole path.
name: youbot_obstacle
description: The paper's example with a sphere on its straight line; the geodesic bends around it
robot: youbot
metric: arc_length
start: [0, pi/6, pi/3, pi/2, 0]        # [rad]
goal: [pi/18, pi/12, pi/18, pi/2, 0]   # [rad]
active: [1, 2, 3]
obstacles:
  - center: [0.26694, 0.035827, 0.175827]   # [m], 70 % along the straight line
    radius: 0.015                           # [m]
floor: -0.1                            # [m]
multistart: false                      # the IK and joint-linear starts: all eight take 1.3 s here, 0.75 s on two cores
collocation:
  intervals: 25
