# UFACTORY xArm7 (7-DOF), from example-robot-data (BSD-3-Clause, upstream xarm_ros2): a bare flange,
# the package ships no gripper. Lengths in metres, angles in radians. See docs/ARMS.md for every field.
name: xarm7
description: UFACTORY xArm7 (7-DOF, numerical IK), bare flange
urdf: example-robot-data:robots/xarm_description/urdf/xarm7.urdf
joints: [joint1, joint2, joint3, joint4, joint5, joint6, joint7]
# EAIK has no decomposition of its seven joints (nor of six with one locked): the numerical IK solves
# all seven, from the home reference and 64 seeded random starts a pose (docs/ARMS.md, "The numerical IK").
ik: {solver: numeric, restarts: 64, seed: 0}
# link_eef is the flange, z out of it. No fingers: the grasp point is 5 cm beyond the flange, and the
# opening is stated (the xArm Gripper's 85 mm stroke), there is no hand to read it from.
tcp: {frame: link_eef, xyz: [0.0, 0.0, 0.05], approach_axis: +z, closing_axis: +x, opening: 0.085}
home:
  # The SRDF's "home" state: the forearm down, the flange pointing down 0.21 m ahead of the base.
  q: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
