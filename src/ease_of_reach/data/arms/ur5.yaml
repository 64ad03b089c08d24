# Universal Robots UR5 with the two-plate gripper of example-robot-data's ur5_gripper.urdf.
# Lengths in metres, angles in radians. See docs/ARMS.md for every field.
name: ur5
description: Universal Robots UR5 (6-DOF) with a two-plate gripper
urdf: example-robot-data:robots/ur_description/urdf/ur5_gripper.urdf
joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
# tool0 is the flange, z out of it; the two plates stand at x = +-0.03 m and reach z = 0.06 m:
# the grasp point is between the plates' tips, the hand moves along +z, the plates close along x.
tcp: {frame: tool0, xyz: [0.0, 0.0, 0.05], approach_axis: +z, closing_axis: +x}
home:
  # Shoulder lifted, elbow bent, wrist down: the IK reference for the joints that wrap.
  q: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
