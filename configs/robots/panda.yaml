# yaml-language-server: $schema=../schemas/robot.schema.json
# Franka Emika Panda (7 revolute joints) from its URDF, panda.urdf beside this file: an unmodified copy of
# example-robot-data 6.0.0's panda_description (Apache-2.0; PROVENANCE.md, licenses/). The two fingers are
# prismatic joints, the second a mimic of the first: both are held closed (locked at 0), so the hand, its
# fingers and the TCP frame are one body with link 7. Gravity is along -z of the base (link0).
# The joint limits are the URDF's: joint 4 lies in [-3.0718, -0.0698] rad and cannot reach 0, so a reference
# and initial positions must stay inside (ailc validate warns otherwise). Effort limits 87 N m (joints 1-4) and
# 12 N m (joints 5-7): `torque_limit: from_urdf` clips the law's torque to them (off here, as the paper's law).
# The URDF states no friction (<dynamics> is absent); the payload link is panda_hand_tcp.
# Use it with: plant: {from: robots/panda.yaml}
plant:
  kind: urdf
  path: panda.urdf
  locked: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}
  gravity: [0.0, 0.0, -9.81]
