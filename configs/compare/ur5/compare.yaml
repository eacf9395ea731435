# yaml-language-server: $schema=../../schemas/sweep.schema.json
# The comparison on the Universal Robots UR5 (issue 23): every controller kind (ailc_ffnn with gamma = 0,
# 0.5, 1; pd; pd_ilc; p_ilc; computed_torque) over the scenarios of ../puma560/compare.yaml, on
# configs/ur5.yaml (the paper's controller tuned for the UR5, gravity on).
#
#   ailc sweep configs/compare/ur5/compare.yaml && ailc report outputs/sweeps/compare-ur5
#
# How the baselines' gains were chosen, as on the Puma:
# - pd, pd_ilc, p_ilc feedback: per joint from the inertia matrix at qd(0) (the posture
#   [0, -pi/2, pi/2, -pi/2, -pi/2, 0]; build(cfg.plant).inertia), M_ii = [1.045, 2.621, 0.851, 0.241,
#   0.253, 0.0171] kg m^2, so that each joint alone is a mass-spring-damper at w = 10 rad/s with damping
#   0.9: Kp = w^2 M_ii, Kd = 2 (0.9) w M_ii. Without gravity compensation PD then leaves static errors
#   G_i / Kp_i of 0.06 rad on joint 2 and 0.19 rad on joint 3 (G_2 = G_3 = 15.9 N m): the floor that
#   learning must beat.
# - pd_ilc learning gains: the paper-arm defaults' ratios to the feedback, Lp = 0.6 Kp, Ld = 0.05 Kd;
#   p_ilc the same Lp.
# - computed_torque: B3's Kp = 400, Kd = 40.
# Scenarios: a 2 kg payload at ee_link (the UR5's rated payload is 5 kg) from iteration 5; a disturbance
# varying from iteration to iteration, of amplitude about a fifth of the torque each joint needs along the
# reference (the wrist, which needs 0.01-0.3 N m, gets 0.05-0.1).
# Cost, reduced on purpose: the base runs 10 iterations of T = 10 s; here each point runs 8 iterations of
# T = 5 s (settled window t >= 2.5 s), and the payload comes at iteration 5. At full cost the sweep's own
# estimate was 67 min of CPU on one core, more than the 2-core machine shared by five sessions could give
# before the numbers were due (docs/robots.md, benchmarks/README.md). For the full cost:
#   ailc sweep configs/compare/ur5/compare.yaml --set simulation.T=10 --set simulation.t_settle=3 --set simulation.iterations=10
#   (the payload still from iteration 5).
base: ../../ur5.yaml
set: {simulation.T: 5.0, simulation.t_settle: 2.5, simulation.iterations: 8}
axes:
  controller:
    ailc_ffnn_g0:   {controller: {kind: ailc_ffnn, adaptation: {gamma1: 0.0, gamma2: 0.0}}}
    ailc_ffnn_g0.5: {controller: {kind: ailc_ffnn, adaptation: {gamma1: 0.5, gamma2: 0.5}}}
    ailc_ffnn_g1:   {controller: {kind: ailc_ffnn, adaptation: {gamma1: 1.0, gamma2: 1.0}}}
    pd:
      controller: {kind: pd, Kp: [104.5, 262.1, 85.08, 24.12, 25.32, 1.714], Kd: [18.81, 47.18, 15.31, 4.341, 4.558, 0.3085], tau_d: 0.005}
    pd_ilc:
      controller: {kind: pd_ilc, Kp: [104.5, 262.1, 85.08, 24.12, 25.32, 1.714], Kd: [18.81, 47.18, 15.31, 4.341, 4.558, 0.3085], tau_d: 0.005,
                   Lp: [62.71, 157.3, 51.05, 14.47, 15.19, 1.028], Ld: [0.9406, 2.359, 0.7657, 0.217, 0.2279, 0.01542]}
    p_ilc:
      controller: {kind: p_ilc, Kp: [104.5, 262.1, 85.08, 24.12, 25.32, 1.714], Kd: [18.81, 47.18, 15.31, 4.341, 4.558, 0.3085], tau_d: 0.005,
                   Lp: [62.71, 157.3, 51.05, 14.47, 15.19, 1.028]}
    computed_torque: {controller: {kind: computed_torque, Kp: 400.0, Kd: 40.0}}
  scenario:
    nominal: {}
    noise:   {measurement: {noise: {sigma: 1.0e-3}, quantization: {counts_per_rev: 65536}}}
    payload: {plant: {payload: {mass: 2.0, from_iteration: 5}}}
    varying_disturbance:
      plant: {disturbance: {kind: iteration_varying, amplitude: [0.1, 5.0, 3.0, 0.1, 0.05, 0.05], frequency: [2.0, 3.0, 2.5, 4.0, 4.0, 4.0], spread: 0.5}}
iterations_to: 1.0e-3
output: ../../../outputs/sweeps/compare-ur5
