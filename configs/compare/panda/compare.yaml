# yaml-language-server: $schema=../../schemas/sweep.schema.json
# The comparison on the Franka Panda (issue 23): every controller kind (ailc_ffnn with gamma = 0, 0.5, 1;
# pd; pd_ilc; p_ilc; computed_torque) over the scenarios of ../puma560/compare.yaml, plus the Panda's own
# torque limits, on configs/panda.yaml (the paper's controller tuned for the Panda, gravity on).
#
#   ailc sweep configs/compare/panda/compare.yaml && ailc report outputs/sweeps/compare-panda
#
# How the baselines' gains were chosen, as on the Puma:
# - pd, pd_ilc, p_ilc feedback: per joint from the inertia matrix at qd(0) (the posture
#   [0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4]; build(cfg.plant).inertia), M_ii = [0.530, 1.554, 0.984, 0.956,
#   0.0434, 0.0543, 0.00668] kg m^2, so that each joint alone is a mass-spring-damper at w = 10 rad/s with
#   damping 0.9: Kp = w^2 M_ii, Kd = 2 (0.9) w M_ii. Without gravity compensation PD then leaves static
#   errors G_i / Kp_i of 0.23 rad on joint 4 (G_4 = 22.0 N m) and 0.42 rad on joint 6 (G_6 = 2.28 N m):
#   the floor that learning must beat.
# - pd_ilc learning gains: the paper-arm defaults' ratios to the feedback, Lp = 0.6 Kp, Ld = 0.05 Kd;
#   p_ilc the same Lp.
# - computed_torque: B3's Kp = 400, Kd = 40 (the error polynomial does not depend on the arm when the
#   model is exact).
# Scenarios: a 2 kg payload at panda_hand_tcp (the Panda's rated payload is 3 kg) from iteration 5; a
# disturbance varying from iteration to iteration, of amplitude about a quarter of the torque each joint
# needs along the reference (joint 7 needs 0.01 N m and gets 0.05); and torque_limits: the URDF's effort
# limits (87 N m on joints 1-4, 12 N m on joints 5-7) clip every law's torque, nominal otherwise.
# Cost, reduced on purpose: the base runs 10 iterations of T = 10 s; here each point runs 8 iterations of
# T = 5 s (settled window t >= 2.5 s), and the payload comes at iteration 5. At full cost the sweep's own
# estimate was 98 min of CPU on one core, more than the 2-core machine shared by five sessions could give
# before the numbers were due (docs/robots.md, benchmarks/README.md). For the full cost:
#   ailc sweep configs/compare/panda/compare.yaml --set simulation.T=10 --set simulation.t_settle=3 --set simulation.iterations=10
#   (the payload still from iteration 5).
base: ../../panda.yaml
set: {simulation.T: 5.0, simulation.t_settle: 2.5, simulation.iterations: 8}
axes:
  controller:
    ailc_ffnn_g0:   {controller: {kind: ailc_ffnn, adaptation: {gamma1: 0.0, gamma2: 0.0}}}
    ailc_ffnn_g0.5: {controller: {kind: ailc_ffnn, adaptation: {gamma1: 0.5, gamma2: 0.5}}}
    ailc_ffnn_g1:   {controller: {kind: ailc_ffnn, adaptation: {gamma1: 1.0, gamma2: 1.0}}}
    pd:
      controller: {kind: pd, Kp: [53.01, 155.4, 98.44, 95.61, 4.338, 5.426, 0.6684], Kd: [9.541, 27.96, 17.72, 17.21, 0.7809, 0.9766, 0.1203], tau_d: 0.005}
    pd_ilc:
      controller: {kind: pd_ilc, Kp: [53.01, 155.4, 98.44, 95.61, 4.338, 5.426, 0.6684], Kd: [9.541, 27.96, 17.72, 17.21, 0.7809, 0.9766, 0.1203], tau_d: 0.005,
                   Lp: [31.8, 93.21, 59.06, 57.37, 2.603, 3.255, 0.401], Ld: [0.477, 1.398, 0.886, 0.8605, 0.03904, 0.04883, 0.006016]}
    p_ilc:
      controller: {kind: p_ilc, Kp: [53.01, 155.4, 98.44, 95.61, 4.338, 5.426, 0.6684], Kd: [9.541, 27.96, 17.72, 17.21, 0.7809, 0.9766, 0.1203], tau_d: 0.005,
                   Lp: [31.8, 93.21, 59.06, 57.37, 2.603, 3.255, 0.401]}
    computed_torque: {controller: {kind: computed_torque, Kp: 400.0, Kd: 40.0}}
  scenario:
    nominal: {}
    noise:   {measurement: {noise: {sigma: 1.0e-3}, quantization: {counts_per_rev: 65536}}}
    payload: {plant: {payload: {mass: 2.0, from_iteration: 5}}}
    varying_disturbance:
      plant: {disturbance: {kind: iteration_varying, amplitude: [0.2, 3.0, 1.5, 5.0, 0.2, 0.5, 0.05], frequency: [2.0, 3.0, 2.5, 4.0, 4.0, 4.0, 4.0], spread: 0.5}}
    torque_limits: {plant: {torque_limit: from_urdf}}
iterations_to: 1.0e-3
output: ../../../outputs/sweeps/compare-panda
