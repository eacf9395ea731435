# yaml-language-server: $schema=../../schemas/sweep.schema.json
# The comparison on the Puma 560 (issue "Baselines, scenarios and comparisons"): the same variants and
# scenarios as ../paper.yaml, on configs/puma560.yaml (the paper's controller tuned for the Puma).
#
#   ailc sweep configs/compare/puma560/compare.yaml && ailc report outputs/sweeps/compare-puma560
#
# How the baselines' gains were chosen (B1-B3 give defaults for the paper's arm only):
# - pd, pd_ilc, p_ilc feedback: per joint from the inertia matrix at qd(0), M_ii = [3.66, 4.41, 0.938,
#   0.193, 0.171, 0.194] kg m^2, so that each joint alone is a mass-spring-damper at w = 10 rad/s with
#   damping 0.9: Kp = w^2 M_ii, Kd = 2 (0.9) w M_ii. Without gravity compensation PD then leaves a static
#   error of G_2 / Kp_2 = 31.6 / 441 = 0.07 rad on joint 2: the floor that learning must beat.
# - pd_ilc learning gains: the paper-arm defaults' ratios to the feedback, Lp = 0.6 Kp, Ld = 0.05 Kd
#   (ailc validate prints B2's rho for them); p_ilc the same Lp.
# - computed_torque: B3's Kp = 400, Kd = 40 (the error polynomial s^2 + 40 s + 400 does not depend on
#   the arm when the model is exact).
base: ../../puma560.yaml
axes:
  controller:
    ailc_ffnn_g0:   {controller: {kind: ailc_ffnn, adaptation: {gamma1: 0.0, gamma2: 0.0}}}
    ailc_ffnn_g0.5: {controller: {kind: ailc_ffnn, adaptation: {gamma1: 0.5, gamma2: 0.5}}}
    ailc_ffnn_g1:   {controller: {kind: ailc_ffnn, adaptation: {gamma1: 1.0, gamma2: 1.0}}}
    pd:
      controller: {kind: pd, Kp: [365.9, 441.4, 93.78, 19.25, 17.13, 19.41], Kd: [65.87, 79.45, 16.88, 3.465, 3.083, 3.494], tau_d: 0.005}
    pd_ilc:
      controller: {kind: pd_ilc, Kp: [365.9, 441.4, 93.78, 19.25, 17.13, 19.41], Kd: [65.87, 79.45, 16.88, 3.465, 3.083, 3.494], tau_d: 0.005,
                   Lp: [219.6, 264.8, 56.27, 11.55, 10.28, 11.65], Ld: [3.293, 3.972, 0.844, 0.1733, 0.1541, 0.1747]}
    p_ilc:
      controller: {kind: p_ilc, Kp: [365.9, 441.4, 93.78, 19.25, 17.13, 19.41], Kd: [65.87, 79.45, 16.88, 3.465, 3.083, 3.494], tau_d: 0.005,
                   Lp: [219.6, 264.8, 56.27, 11.55, 10.28, 11.65]}
    computed_torque: {controller: {kind: computed_torque, Kp: 400.0, Kd: 40.0}}
  scenario:
    nominal: {}
    noise:   {measurement: {noise: {sigma: 1.0e-3}, quantization: {counts_per_rev: 65536}}}
    payload: {plant: {payload: {mass: 2.0, from_iteration: 6}}}
    varying_disturbance:
      plant: {disturbance: {kind: iteration_varying, amplitude: [5.0, 5.0, 2.0, 0.5, 0.5, 0.5], frequency: [2.0, 3.0, 2.5, 4.0, 4.0, 4.0], spread: 0.5}}
iterations_to: 1.0e-3
output: ../../../outputs/sweeps/compare-puma560
