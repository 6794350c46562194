# Universal Robots UR5, by the product of exponentials.
# Source: K. M. Lynch and F. C. Park, Modern Robotics: Mechanics, Planning, and Control,
# Cambridge University Press, 2017, Example 4.5 (screw axes in the space frame and M = g_st(0)),
# with W1 = 0.109, W2 = 0.082, L1 = 0.425, L2 = 0.392, H1 = 0.089, H2 = 0.095 m. Each axis is
# given by its direction and the joint's physical position at theta = 0, which yields the book's
# screw axes exactly (tests/test_robots.py checks them). Joint ranges +-360 deg and speeds
# 180 deg/s from the UR5 data sheet; the acceleration limit is our choice.
name: ur5
source: Lynch & Park, Modern Robotics (2017), Example 4.5; UR5 data sheet (ranges, speeds)
joints:
  - {axis: [0, 0, 1],  point: [0, 0, 0],             limits: [-2*pi, 2*pi], velocity_limit: pi, acceleration_limit: 3}
  - {axis: [0, 1, 0],  point: [0, 0, 0.089],         limits: [-2*pi, 2*pi], velocity_limit: pi, acceleration_limit: 3}
  - {axis: [0, 1, 0],  point: [0.425, 0, 0.089],     limits: [-2*pi, 2*pi], velocity_limit: pi, acceleration_limit: 3}
  - {axis: [0, 1, 0],  point: [0.817, 0, 0.089],     limits: [-2*pi, 2*pi], velocity_limit: pi, acceleration_limit: 3}
  - {axis: [0, 0, -1], point: [0.817, 0.109, 0.089], limits: [-2*pi, 2*pi], velocity_limit: pi, acceleration_limit: 3}
  - {axis: [0, 1, 0],  point: [0.817, 0.109, -0.006], limits: [-2*pi, 2*pi], velocity_limit: pi, acceleration_limit: 3}
home:                             # M: tool at (L1 + L2, W1 + W2, H1 - H2)
  - [-1, 0, 0, 0.817]
  - [0, 0, 1, 0.191]
  - [0, 1, 0, -0.006]
  - [0, 0, 0, 1]
collision_radius: 0.05
