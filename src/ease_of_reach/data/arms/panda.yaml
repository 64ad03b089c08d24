# Franka Emika Panda (7-DOF) with its hand, fingers held open; joint 7 searched for the analytical IK.
# Lengths in metres, angles in radians. See docs/ARMS.md for every field.
name: panda
description: Franka Emika Panda (7-DOF, joint 7 searched for IK) with its hand, fingers open
urdf: example-robot-data:robots/panda_description/urdf/panda.urdf
joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
fixed_joints: {panda_finger_joint1: 0.04, panda_finger_joint2: 0.04}
# The IK solves joints 1-6 in closed form with joint 7 (the redundancy) searched: a sweep over its whole
# range at most 0.2 rad apart and at the four values it was once locked at (-pi/4, 0, pi/4, pi/2), so
# that it finds every IK branch they found, bisected down to 0.0125 rad where the solution set changes
# (docs/ARMS.md, `redundancy`). Against a dense reference (joint 7 at 666 values 0.5 degrees apart, the
# empty default scene's 8 x 8 cells 0.18 m apart) the four values alone missed 8.4 % of the grasps,
# the search misses 0.3 % (docs/MODEL.md, "The Panda's joint 7").
redundancy: {joint: panda_joint7, step: 0.2, refine: 0.0125, include: [-0.7853981633974483, 0.0, 0.7853981633974483, 1.5707963267948966]}
# panda_hand_tcp: between the finger tips; the hand moves along +z, the fingers close along y.
tcp: {frame: panda_hand_tcp, approach_axis: +z, closing_axis: +y}
home:
  # The SRDF's "default" state.
  q: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
  # Hand down with the fingers closing along the base's y needs joint 7 outside its range: roll it.
  ee_roll: 3.141592653589793
