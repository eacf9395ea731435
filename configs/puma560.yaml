# yaml-language-server: $schema=schemas/experiment.schema.json
# The paper's controller (controller.kind: ailc_ffnn) on the Puma 560 with
# gravity (configs/robots/puma560.yaml). Measured, and what it does NOT show:
# docs/robots.md, "The paper's controller on these robots". It tracks
# (settled error below 1e-3 rad on every joint from iteration 1) and improves
# over the iterations, by 1.7-7.1x per joint, NOT the 5x of issue 8 on every joint.
#
# Reference: q_i = offset_i + 0.3 sin t about the toolbox's nominal posture
#   qn = [0, pi/4, pi, 0, pi/4, 0]: q5 stays in [0.49, 1.09] (the wrist is
#   singular at q5 = 0), elbow and shoulder far from the stretched arm; all
#   joints well inside the Puma's limits.
# Initial positions: errors of 0.1-0.2 rad (iteration 1), 0.05, then 0.03.
# Kc = [25, 10]: Ac = (s + 5)^2 (see configs/planar3.yaml for why).
# Ko: auto (matched, strict). lam = l0 = 10 as the paper.
# tau = 1e-4, dt = 2.5e-5 as the paper (tau = 1e-3 diverged on planar3 in
#   iteration 1; not tried on the Puma, whose wrist joints carry 0.2 kg m^2).
# FNN: 8 diagonal rules on the reference (rule k = the reference's state at
#   phase 2 pi k / 8), sigma = 1.5 x the amplitude = 0.45: with 12 inputs a
#   narrower Gaussian makes the product vanish between rules.
# Robust term: per joint theta and m, switching tanh, width 0.01; beta1 = 2e6.
#   Same reasons as planar3.
# T = 10 s, 10 iterations: 10-18 s of wall time per iteration on a loaded
#   2-core machine.
name: puma560
plant: {from: robots/puma560.yaml}
reference: {kind: sinusoid, amplitude: 0.3, frequency: 1.0, phase: 0.0, offset: [0.0, 0.7853981633974483, 3.141592653589793, 0.0, 0.7853981633974483, 0.0]}
initial_conditions:
  positions:
    - [0.1, 0.5854, 3.3416, -0.1, 0.8854, 0.1]
    - [-0.05, 0.8854, 3.0416, 0.05, 0.7354, -0.05]
    - [0.03, 0.7354, 3.1916, -0.03, 0.8154, 0.03]
  then: repeat_last
controller:
  observer: {Kc: [25.0, 10.0], Ko: auto, matching: strict}
  tau: 1.0e-4
  normalization: {per_joint: true}
  fnn:
    centers: [[0.0, 0.2121, 0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121], [0.7854, 0.9975, 1.0854, 0.9975, 0.7854, 0.5733, 0.4854, 0.5733], [3.1416, 3.3537, 3.4416, 3.3537, 3.1416, 2.9295, 2.8416, 2.9295], [0.0, 0.2121, 0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121], [0.7854, 0.9975, 1.0854, 0.9975, 0.7854, 0.5733, 0.4854, 0.5733], [0.0, 0.2121, 0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121], [0.3, 0.2121, 0.0, -0.2121, -0.3, -0.2121, 0.0, 0.2121]]
    sigmas: [[0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45], [0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45]]
  robust: {per_joint: true, switching: tanh, width: 0.01}
  adaptation: {beta1: 2.0e+6}
simulation: {T: 10.0, dt: 2.5e-5, record_dt: 1.0e-3, iterations: 10, t_settle: 3.0}
output: {path: outputs/puma560.h5}
