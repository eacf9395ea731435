# yaml-language-server: $schema=schemas/experiment.schema.json
# The paper case with pure iteration-domain adaptation, gamma1 = gamma2 = 1:
# the algebraic law W_j(t) = W_(j-1)(t) + beta1 xi_j ephi_j^T (spec 7).
name: paper-gamma1
plant: {kind: two_link_planar, m1: 10.0, m2: 5.0, l1: 1.0, l2: 0.5, lc1: 0.5, lc2: 0.25, I1: 0.83, I2: 0.3, gravity: 0.0}
reference: {kind: sinusoid, amplitude: [1.0, 1.0], frequency: [1.0, 1.0], phase: [0.0, 0.0], offset: [0.0, 0.0]}
initial_conditions:
  positions: [[0.05, 0.3], [0.25, 0.8], [0.14, 0.6], [0.09, 0.4], [-0.1, 0.5]]
  then: repeat_last
  velocity: zero
  boundary_layer: auto
controller:
  observer: {Kc: [4.0, 4.0], Ko: [16.0, 9.0], matching: warn}
  lam: 10.0
  l0: 10.0
  tau: 1.0e-4
  normalization: {delta1: 0.01, delta2: 0.01, signal: ubar, per_joint: false}
  fnn: {centers: [-1.0, -0.5, 0.0, 0.5, 1.0], sigmas: 0.25, rules: diagonal, W0: 0.0}
  robust: {theta0: 0.1, per_joint: false, switching: sign, width: 1.0e-3}
  adaptation: {gamma1: 1.0, gamma2: 1.0, beta1: 500.0, beta2: 500.0, leakage: 0.0}
simulation: {T: 15.0, dt: 2.5e-5, record_dt: 1.0e-3, iterations: 10, t_settle: 5.0, in_layer_tol: 1.0e-4}
output: {path: outputs/paper-gamma1.h5}
