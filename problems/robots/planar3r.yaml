# A planar 3R arm: three parallel z axes, links 0.30, 0.25, 0.15 m along x at theta = 0.
# Its end-effector stays in the plane z = 0: x = sum_i l_i cos(theta_1 + ... + theta_i), likewise y.
name: planar3r
source: textbook planar arm (analytic forward kinematics), uniform links
joints:
  - {twist: [0, 0, 0, 0, 0, 1],     limits: [-2.8, 2.8], velocity_limit: 1.0, acceleration_limit: 2.0, mass: 1.0, center_of_mass: [0.15, 0, 0]}
  - {twist: [0, -0.3, 0, 0, 0, 1],  limits: [-2.8, 2.8], velocity_limit: 1.0, acceleration_limit: 2.0, mass: 0.8, center_of_mass: [0.425, 0, 0]}
  - {twist: [0, -0.55, 0, 0, 0, 1], limits: [-2.8, 2.8], velocity_limit: 1.0, acceleration_limit: 2.0, mass: 0.5, center_of_mass: [0.625, 0, 0]}
home:                                # tool at the end of link 3
  - [1, 0, 0, 0.7]
  - [0, 1, 0, 0]
  - [0, 0, 1, 0]
  - [0, 0, 0, 1]
collision_radius: 0.03
