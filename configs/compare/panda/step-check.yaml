# yaml-language-server: $schema=../../schemas/sweep.schema.json
# The step check of compare.yaml beside this file, on the points its table leads with (docs/robots.md):
# gamma = 0.5, gamma = 1 and pd_ilc, nominal, under noise, the payload and the torque limits: at dt/2
# = 1.25e-5 s, compared with compare.yaml's by scripts/compare_step_check.py
# (--subset: only these points). The full step check (every point at dt/2) was too long for the 2-core
# machine shared by five sessions. The variants are compare.yaml's, copied: keep them equal.
#
#   ailc sweep configs/compare/panda/step-check.yaml
#   python scripts/compare_step_check.py --subset outputs/sweeps/compare-panda outputs/sweeps/compare-panda-dt2
base: ../../panda.yaml
set: {simulation.T: 5.0, simulation.t_settle: 2.5, simulation.iterations: 8, simulation.dt: 1.25e-5}
axes:
  controller:
    ailc_ffnn_g0.5: {controller: {kind: ailc_ffnn, adaptation: {gamma1: 0.5, gamma2: 0.5}}}
    ailc_ffnn_g1: {controller: {kind: ailc_ffnn, adaptation: {gamma1: 1.0, gamma2: 1.0}}}
    pd_ilc: {controller: {kind: pd_ilc, Kp: [53.01, 155.4, 98.44, 95.61, 4.338, 5.426, 0.6684], Kd: [9.541, 27.96, 17.72, 17.21, 0.7809, 0.9766, 0.1203], tau_d: 0.005, Lp: [31.8, 93.21, 59.06, 57.37, 2.603, 3.255, 0.401], Ld: [0.477, 1.398, 0.886, 0.8605, 0.03904, 0.04883, 0.006016]}}
  scenario:
    nominal: {}
    noise:   {measurement: {noise: {sigma: 1.0e-3}, quantization: {counts_per_rev: 65536}}}
    payload: {plant: {payload: {mass: 2.0, from_iteration: 5}}}
    torque_limits: {plant: {torque_limit: from_urdf}}
iterations_to: 1.0e-3
output: ../../../outputs/sweeps/compare-panda-dt2
