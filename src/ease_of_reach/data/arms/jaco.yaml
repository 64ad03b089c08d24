# The Kinova JACO2 6-DOF with two fingers (j2s6s200), from example-robot-data: the default arm.
# Lengths in metres, angles in radians. See docs/ARMS.md for every field.
name: jaco
description: Kinova JACO2 6-DOF, 2 fingers (j2s6s200)
urdf: example-robot-data:robots/kinova_description/robots/kinova.urdf
joints: [j2s6s200_joint_1, j2s6s200_joint_2, j2s6s200_joint_3, j2s6s200_joint_4, j2s6s200_joint_5, j2s6s200_joint_6]
# The grasp frame: the point between the finger tips; the hand moves along +x, the fingers close along +y.
tcp: {frame: j2s6s200_end_effector, approach_axis: +x, closing_axis: +y}
home:
  # The SRDF's arm_up state, joint 3 wrapped into its limits: collision-free. IK's reference for the
  # joints that wrap (1, 4, 6).
  q: [1.5707963267948966, 2.618, 4.71238898038469, 3.141592653589793, 2.618, 0.0]
  # Of the IK branches that put the hand at the home pose, the collision-free one nearest (weighted
  # sum of |q - prefer_q|) to the upper arm vertical (joint 2 at pi), then to the home elbow.
  prefer_q: [0.0, 3.141592653589793, 4.71238898038469, 0.0, 0.0, 0.0]
  prefer_weights: [0.0, 1.0, 0.01, 0.0, 0.0, 0.0]
