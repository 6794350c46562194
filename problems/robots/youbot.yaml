# The KUKA youBot arm as a robot file: the built-in model, number for number.
name: youbot
source: Zhang & Zhou, Table I and eqs. 8-11; velocity and torque limits from the youBot URDF
joints:                       # twists as in the paper's eqs. 9-11, here by axis and point
  - {axis: [0, 0, 1], point: [0, 0, 0],     limits: [-2.95, 2.95], velocity_limit: pi/2, acceleration_limit: 2, torque_limit: 9.5, mass: 1.39, center_of_mass: [0, 0, 0.038]}
  - {axis: [0, 1, 0], point: [0, 0, 0.075], limits: [-1.13, 1.57], velocity_limit: pi/2, acceleration_limit: 2, torque_limit: 9.5, mass: 1.32, center_of_mass: [0, 0, 0.153]}
  - {axis: [0, 1, 0], point: [0, 0, 0.23],  limits: [-2.64, 2.55], velocity_limit: pi/2, acceleration_limit: 2, torque_limit: 6, mass: 0.82, center_of_mass: [0, 0, 0.298]}
  - {axis: [0, 1, 0], point: [0, 0, 0.365], limits: [-1.79, 1.79], velocity_limit: pi/2, acceleration_limit: 2, torque_limit: 2, mass: 0.77, center_of_mass: [0, 0, 0.406]}
  - {axis: [0, 0, 1], point: [0, 0, 0.446], limits: [-2.92, 2.92], velocity_limit: pi/2, acceleration_limit: 2, torque_limit: 1, mass: 0.69, center_of_mass: [0, 0, 0.515]}
home:                         # g_st(0), eq. 8: fully extended upward, l1 + ... + l5 = 0.583 m
  - [1, 0, 0, 0]
  - [0, 1, 0, 0]
  - [0, 0, 1, 0.583]
  - [0, 0, 0, 1]
link_radius: 0.03             # [m] inertia cylinders (geoplan/dynamics.py)
collision_radius: 0.04        # [m] spheres covering each link
