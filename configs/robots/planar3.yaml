# yaml-language-server: $schema=../schemas/robot.schema.json
# A three-link planar arm in a vertical plane (kind planar): gravity along -y,
# q1 from the x axis, q2, q3 relative, as in two_link_planar.
# Not a published robot: the dimensions of a small laboratory arm, chosen for
# this example. Each link is a uniform slender rod (lc = l / 2,
# I = m l^2 / 12 about its centre of mass); the masses include a motor at
# the joint and are rounded. SI units: m, kg, kg m^2.
# Use it with: plant: {from: robots/planar3.yaml}
plant:
  kind: planar
  gravity: 9.81
  links:
    - {l: 0.5, m: 4.0, lc: 0.25, I: 0.08333333333333333}   # 4.0 * 0.5^2 / 12
    - {l: 0.4, m: 3.0, lc: 0.20, I: 0.04}                  # 3.0 * 0.4^2 / 12
    - {l: 0.3, m: 2.0, lc: 0.15, I: 0.015}                 # 2.0 * 0.3^2 / 12
