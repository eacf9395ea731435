# yaml-language-server: $schema=../schemas/robot.schema.json
# The paper's two-link planar arm (spec section 8 of docs/spec/controller.md),
# in its closed form (kind two_link_planar, spec 1). SI units. The paper's
# arm moves in a horizontal plane (gravity 0); give gravity: 9.81 for a
# vertical plane (gravity along -y, q1 from the x axis).
# Use it with: plant: {from: robots/paper_two_link.yaml}
plant:
  kind: two_link_planar
  m1: 10.0
  m2: 5.0
  l1: 1.0
  l2: 0.5
  lc1: 0.5
  lc2: 0.25
  I1: 0.83
  I2: 0.3
  gravity: 0.0
