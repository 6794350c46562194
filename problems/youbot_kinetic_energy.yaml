# Kinetic-energy metric (the paper's Sec. III.A and future work): G = M(q), the joint-space
# inertia matrix from Table I's masses and centres of mass (cylinder links, see geoplan/dynamics.py).
# Its geodesic is the path of least kinetic energy between the poses.
name: youbot_kinetic_energy
description: Minimum kinetic-energy path (G = M(q)) between the paper's poses
robot: youbot
metric: kinetic_energy
start: [0, pi/6, pi/3, pi/2, 0]        # [rad]
goal: [pi/18, pi/12, pi/18, pi/2, 0]   # [rad]
active: [1, 2, 3]
collocation:
  intervals: 50
timing:
  torque: true
