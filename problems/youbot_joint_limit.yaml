# The straight line between these poses would take joint 2 to -1.46 rad, beyond its limit of
# -1.13 rad: the geodesic bends to stay inside the limits on the whole path.
name: youbot_joint_limit
description: The straight line would break joint 2's lower limit; the geodesic keeps to the limits
robot: youbot
metric: arc_length
start: [-1.566, -0.401, 0.139, pi/2, 0]   # [rad]
goal: [-1.066, 0.039, 1.704, pi/2, 0]     # [rad]
active: [1, 2, 3]
collocation:
  intervals: 50
timing: {}                                # TOPP-RA with the youBot's limits
compare: [shooting, shooting_from_collocation, joint_linear]  # the paper's shooting fails here: check collocation too
