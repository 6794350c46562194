# The UR5 of ur5.yaml from its URDF (problems/robots/ur5.urdf, ros-industrial's ur_description):
# the same frames and zero configuration, the URDF's exact lengths (Lynch & Park round them to the
# millimetre: the tool positions differ by up to 0.8 mm) and its inertias, so its torque-limited
# timing is the real arm's.
name: ur5_urdf
description: UR5 from its URDF, joints 1-3 with the wrist held; the straight line, torque-limited timing
robot: {urdf: robots/ur5.urdf, tip: tool0, acceleration_limit: 3}
metric: arc_length
start: [0, -1.2, 1.5, -1.9, -1.57, 0]   # [rad], as ur5.yaml
goal: [0.6, -1.0, 1.0, -1.9, -1.57, 0]  # [rad]
active: [1, 2, 3]
collocation:
  intervals: 50
timing:
  torque: true                          # the URDF's efforts, 150 N m (joints 1-3), 28 N m (wrist)
