# yaml-language-server: $schema=../schemas/robot.schema.json
# Universal Robots UR5 (6 revolute joints) from its URDF, ur5.urdf beside this file: an unmodified copy of
# example-robot-data 6.0.0's ur_description ur5_robot.urdf (BSD; PROVENANCE.md, licenses/). Its joint limits
# are +-2 pi (the elbow +-pi); effort limits 150 N m (joints 1-3) and 28 N m (joints 4-6), used by `torque_limit: from_urdf`
# (off here). The URDF's <dynamics damping="0.0" friction="0.0"> give no friction. The payload link is ee_link.
# Use it with: plant: {from: robots/ur5.yaml}
plant:
  kind: urdf
  path: ur5.urdf
  gravity: [0.0, 0.0, -9.81]
