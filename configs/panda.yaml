# yaml-language-server: $schema=schemas/experiment.schema.json
# The paper's controller (controller.kind: ailc_ffnn) on the Franka Panda with gravity
# (configs/robots/panda.yaml: its URDF, fingers locked, 7 joints). Measured: docs/robots.md, "The Panda
# and the UR5". It shows that the Puma's tuning carries over unchanged to a 7-joint URDF arm: at the
# last of 10 iterations the settled error (t >= 3 s) is below 1e-3 rad on every joint and below
# iteration 1's on every joint (by 1.7-4.3x, not 5x).
#
# Reference: q_i = offset_i + 0.3 sin t about the "ready" posture qn = [0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4]:
#   joint 2 in [-1.09, -0.49] (limits +-1.76), joint 4 in [-2.66, -2.06] (limits [-3.07, -0.07]: it
#   cannot reach 0, the stretched elbow), joint 6 in [1.27, 1.87] (limits [-0.02, 3.75]), the others
#   within +-0.3 of 0 or pi/4 (limits +-2.90). Away from singularities: the smallest singular value of the
#   TCP's 6x7 Jacobian (Pinocchio) stays above 0.19 along the reference (0.22 at qn); cond(M) at qd(0) = 310.
# Initial positions: errors of 0.1-0.2 rad (iteration 1), 0.05-0.1, then 0.03-0.05, inside every limit.
# The controller's choices are the Puma's (configs/puma560.yaml says why each):
# Kc = [25, 10]: Ac = (s + 5)^2. Ko: auto (matched, strict). lam = l0 = 10 as the paper.
# tau = 1e-4, dt = 2.5e-5 as the paper: affordable here (a full iteration of T = 10 s takes 7-15 s of
#   wall time on the loaded 2-core machine, benchmarks/README.md), so not enlarged.
# FNN: 8 diagonal rules on the reference (rule k = the reference's state at phase 2 pi k / 8), sigma =
#   1.5 x the amplitude = 0.45 (14 inputs).
# Robust term: per joint theta and m, switching tanh, width 0.01; beta1 = 2e6.
# The first try with these gains met the target, so nothing was tuned for the Panda; the runs and what
# they do not show are in docs/robots.md.
# T = 10 s, 10 iterations.
name: panda
plant: {from: robots/panda.yaml}
reference: {kind: sinusoid, amplitude: 0.3, frequency: 1.0, phase: 0.0, offset: [0.0, -0.7853981633974483, 0.0, -2.356194490192345, 0.0, 1.5707963267948966, 0.7853981633974483]}
initial_conditions:
  positions:
    - [0.1, -0.9854, 0.2, -2.4562, 0.1, 1.7208, 0.6854]
    - [-0.05, -0.6854, -0.1, -2.3062, -0.05, 1.5208, 0.8354]
    - [0.03, -0.8354, 0.05, -2.3862, 0.03, 1.6008, 0.7554]
  then: repeat_last
controller:
  observer: {Kc: [25.0, 10.0], Ko: auto, matching: strict}
  tau: 1.0e-4
  normalization: {per_joint: true}
  fnn:
    centers: [[0.0, 0.2121, 0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121], [-0.7854, -0.5733, -0.4854, -0.5733, -0.7854, -0.9975, -1.0854, -0.9975], [0.0, 0.2121, 0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121], [-2.3562, -2.1441, -2.0562, -2.1441, -2.3562, -2.5683, -2.6562, -2.5683], [0.0, 0.2121, 0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121], [1.5708, 1.7829, 1.8708, 1.7829, 1.5708, 1.3587, 1.2708, 1.3587], [0.7854, 0.9975, 1.0854, 0.9975, 0.7854, 0.5733, 0.4854, 0.5733], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121]]
    sigmas: [[0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45]]
  robust: {per_joint: true, switching: tanh, width: 0.01}
  adaptation: {beta1: 2.0e+6}
simulation: {T: 10.0, dt: 2.5e-5, record_dt: 1.0e-3, iterations: 10, t_settle: 3.0}
output: {path: outputs/panda.h5}
