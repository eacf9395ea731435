# yaml-language-server: $schema=schemas/experiment.schema.json
# The paper's controller (controller.kind: ailc_ffnn) on a 3-link arm in a
# vertical plane under gravity (configs/robots/planar3.yaml). Measured, and
# what it does NOT show: docs/robots.md, "The paper's controller on these robots".
# It tracks (settled error 1.4e-3 rad or less from iteration 1) and improves
# over the iterations, but by 2.5-3.2x per joint, NOT the 5x of issue 8.
#
# Reference: q_i = offset_i + 0.5 sin t about [0.3, 0.8, 0.8] rad: elbow and
#   wrist stay bent (0.3..1.3 rad), away from the stretched singularity q2 = q3 = 0.
# Initial positions: errors of 0.05-0.2 rad (iteration 1), then smaller ones.
# Kc = [25, 10]: Ac = (s + 5)^2, not the paper's (s + 2)^2. At DC the
#   observer passes only k2c / (lam l0) of a constant error into et (0.04 with
#   the paper's Kc, 0.25 here), so gravity's offset shows 6x more in ea, and
#   the transient of the initial error is over by t_settle = 3 s.
# Ko: auto (matched, strict). lam = l0 = 10 as the paper.
# tau = 1e-4, dt = 2.5e-5 as the paper: with tau = 1e-3 (dt = 2.5e-4) the loop
#   diverged in iteration 1 with any switching; the lag of 1/F(tau s) is
#   what the robust term's switching meets (see docs/robots.md).
# FNN: 8 diagonal rules placed ON the reference: rule k is the reference's
#   state at phase 2 pi k / 8 (centers qd_i, qd'_i there), sigma = 0.5 rad
#   (rad/s) = the amplitude, so neighbouring rules overlap (a product of 6
#   Gaussians stays about 0.6 half-way between two). The paper's centers
#   [-1..1], sigma 0.25, gave a basis of 1e-7 here: the network did nothing.
# Robust term: per joint theta and m (one theta for the arm let the joint that
#   needs the most torque set the switching gain of the lightest one, and
#   diverged); switching tanh with width 0.01: sign diverged (see the doc).
# beta1 = 2e6 (paper 500): the network learns the torque in the first
#   seconds of iteration 1 (fnn' + l0 fnn = rne(qd, qd', qd'') to 1 %,
#   tests/test_robot_experiments.py), which is also why later iterations
#   have little left to learn.
# T = 10 s, 10 iterations: about 8 s of wall time per iteration here.
name: planar3
plant: {from: robots/planar3.yaml}
reference: {kind: sinusoid, amplitude: 0.5, frequency: 1.0, phase: 0.0, offset: [0.3, 0.8, 0.8]}
initial_conditions:
  positions: [[0.35, 0.6, 1.0], [0.1, 1.0, 0.6], [0.4, 0.7, 0.9], [0.25, 0.9, 0.7], [0.35, 0.75, 0.85]]
  then: repeat_last
controller:
  observer: {Kc: [25.0, 10.0], Ko: auto, matching: strict}
  tau: 1.0e-4
  normalization: {per_joint: true}
  fnn:
    centers: [[0.3, 0.6536, 0.8, 0.6536, 0.3, -0.0536, -0.2, -0.0536], [0.8, 1.1536, 1.3, 1.1536, 0.8, 0.4464, 0.3, 0.4464], [0.8, 1.1536, 1.3, 1.1536, 0.8, 0.4464, 0.3, 0.4464], [0.5, 0.3536, 0.0, -0.3536, -0.5, -0.3536, 0.0, 0.3536], [0.5, 0.3536, 0.0, -0.3536, -0.5, -0.3536, 0.0, 0.3536], [0.5, 0.3536, 0.0, -0.3536, -0.5, -0.3536, 0.0, 0.3536]]
    sigmas: [[0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5], [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5], [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5], [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5], [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5], [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]]
  robust: {per_joint: true, switching: tanh, width: 0.01}
  adaptation: {beta1: 2.0e+6}
simulation: {T: 10.0, dt: 2.5e-5, record_dt: 1.0e-3, iterations: 10, t_settle: 3.0}
output: {path: outputs/planar3.h5}
