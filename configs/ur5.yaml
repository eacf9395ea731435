# yaml-language-server: $schema=schemas/experiment.schema.json
# The paper's controller (controller.kind: ailc_ffnn) on the Universal Robots UR5 with gravity
# (configs/robots/ur5.yaml: its URDF, 6 joints). Measured: docs/robots.md, "The Panda and the UR5".
# It shows that the Puma's tuning carries over unchanged to a 6-joint URDF arm: at the last of 10
# iterations the settled error (t >= 3 s) is below 1e-3 rad on every joint and below iteration 1's on
# every joint (docs/robots.md gives the ratios; not 5x).
#
# Reference: q_i = offset_i + 0.3 sin t about the posture qn = [0, -pi/2, pi/2, -pi/2, -pi/2, 0]: the
#   upper arm up, the forearm level, the wrist bent (joint 5 at -pi/2, far from the wrist singularity at
#   0), the elbow at pi/2 +- 0.3 (limits +-pi; stretched at 0). Every joint stays within 0.3 rad of qn,
#   far inside the limits (+-2 pi, the elbow +-pi). The smallest singular value of ee_link's 6x6
#   Jacobian (Pinocchio) stays above 0.16 along the reference (0.22 at qn); cond(M) at qd(0) = 183.
# Initial positions: errors of 0.1-0.2 rad (iteration 1), 0.05-0.1, then 0.03-0.05.
# The controller's choices are the Puma's (configs/puma560.yaml says why each):
# Kc = [25, 10]: Ac = (s + 5)^2. Ko: auto (matched, strict). lam = l0 = 10 as the paper.
# tau = 1e-4, dt = 2.5e-5 as the paper: affordable (benchmarks/README.md), so not enlarged.
# FNN: 8 diagonal rules on the reference (rule k = the reference's state at phase 2 pi k / 8), sigma =
#   1.5 x the amplitude = 0.45 (12 inputs).
# Robust term: per joint theta and m, switching tanh, width 0.01; beta1 = 2e6.
# The first try with these gains met the target, so nothing was tuned for the UR5; the runs and what
# they do not show are in docs/robots.md.
# T = 10 s, 10 iterations.
name: ur5
plant: {from: robots/ur5.yaml}
reference: {kind: sinusoid, amplitude: 0.3, frequency: 1.0, phase: 0.0, offset: [0.0, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966, -1.5707963267948966, 0.0]}
initial_conditions:
  positions:
    - [0.1, -1.7708, 1.7708, -1.6708, -1.4708, 0.15]
    - [-0.05, -1.4708, 1.4708, -1.5208, -1.6208, -0.05]
    - [0.03, -1.6208, 1.6208, -1.6008, -1.5408, 0.03]
  then: repeat_last
controller:
  observer: {Kc: [25.0, 10.0], Ko: auto, matching: strict}
  tau: 1.0e-4
  normalization: {per_joint: true}
  fnn:
    centers: [[0.0, 0.2121, 0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121], [-1.5708, -1.3587, -1.2708, -1.3587, -1.5708, -1.7829, -1.8708, -1.7829], [1.5708, 1.7829, 1.8708, 1.7829, 1.5708, 1.3587, 1.2708, 1.3587], [-1.5708, -1.3587, -1.2708, -1.3587, -1.5708, -1.7829, -1.8708, -1.7829], [-1.5708, -1.3587, -1.2708, -1.3587, -1.5708, -1.7829, -1.8708, -1.7829], [0.0, 0.2121, 0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121]]
    sigmas: [[0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45]]
  robust: {per_joint: true, switching: tanh, width: 0.01}
  adaptation: {beta1: 2.0e+6}
simulation: {T: 10.0, dt: 2.5e-5, record_dt: 1.0e-3, iterations: 10, t_settle: 3.0}
output: {path: outputs/ur5.h5}
