# yaml-language-server: $schema=../schemas/robot.schema.json
# Unimation Puma 560: standard DH kinematics and the dynamic parameters of
#   B. Armstrong, O. Khatib and J. Burdick, "The explicit dynamic model and
#   inertial parameters of the PUMA 560 arm", Proc. IEEE ICRA 1986, pp. 510-518,
# as tabulated in Corke's Robotics Toolbox: roboticstoolbox.models.DH.Puma560
# (robotics-toolbox-python 1.5; see also P. Corke and B. Armstrong-Helouvry,
# "A search for consensus among model parameters reported for the PUMA 560
# robot", ICRA 1994). tests/test_robot_files.py checks this file against it.
#
# SI units: m, rad, kg, kg m^2. d1 = 26.45 in (mounting surface to shoulder
# axis, the toolbox's pedestal), alpha = +-pi/2. I is about the centre of mass
# in the link frame [Ixx, Iyy, Izz]; G^2 Jm (motor inertia through the
# gearbox) is part of the inertia matrix. m1 = 0 as in the toolbox (Armstrong
# et al. give no value; link 1 only turns about its own axis, Iyy = 0.35).
#
# The toolbox's motor-side friction (B, Tc) is not used: friction here is
# joint-side. Its joint-side equivalents, should you want them, are
# Fv = G^2 B = [5.80, 9.50, 3.98, 0.412, 0.427, 0.216] N m s/rad and
# Fc = |G| Tc (asymmetric in the toolbox), e.g. plant.friction.viscous.
# Use it with: plant: {from: robots/puma560.yaml}
plant:
  kind: serial_dh
  gravity: [0.0, 0.0, -9.81]
  links:
    - {a: 0.0,    alpha: 1.5707963267948966,  d: 0.67183, offset: 0.0, m: 0.0,  r: [0.0, 0.0, 0.0],
       I: [0.0, 0.35, 0.0], Jm: 200.0e-6, G: -62.6111}
    - {a: 0.4318, alpha: 0.0,                 d: 0.0,     offset: 0.0, m: 17.4, r: [-0.3638, 0.006, 0.2275],
       I: [0.13, 0.524, 0.539], Jm: 200.0e-6, G: 107.815}
    - {a: 0.0203, alpha: -1.5707963267948966, d: 0.15005, offset: 0.0, m: 4.8,  r: [-0.0203, -0.0141, 0.070],
       I: [0.066, 0.086, 0.0125], Jm: 200.0e-6, G: -53.7063}
    - {a: 0.0,    alpha: 1.5707963267948966,  d: 0.4318,  offset: 0.0, m: 0.82, r: [0.0, 0.019, 0.0],
       I: [1.8e-3, 1.3e-3, 1.8e-3], Jm: 33.0e-6, G: 76.0364}
    - {a: 0.0,    alpha: -1.5707963267948966, d: 0.0,     offset: 0.0, m: 0.34, r: [0.0, 0.0, 0.0],
       I: [0.3e-3, 0.4e-3, 0.3e-3], Jm: 33.0e-6, G: 71.923}
    - {a: 0.0,    alpha: 0.0,                 d: 0.0,     offset: 0.0, m: 0.09, r: [0.0, 0.0, 0.032],
       I: [0.15e-3, 0.15e-3, 0.04e-3], Jm: 33.0e-6, G: 76.686}
