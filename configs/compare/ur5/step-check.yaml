# yaml-language-server: $schema=../../schemas/sweep.schema.json
# The step check of compare.yaml beside this file, on the points its table leads with (docs/robots.md):
# gamma = 0.5, gamma = 1 and pd_ilc, nominal, under noise and the payload: at dt/2 = 1.25e-5 s, compared with compare.yaml's by scripts/compare_step_check.py
# (--subset: only these points). The full step check (every point at dt/2) was too long for the 2-core
# machine shared by five sessions. The variants are compare.yaml's, copied: keep them equal.
#
#   ailc sweep configs/compare/ur5/step-check.yaml
#   python scripts/compare_step_check.py --subset outputs/sweeps/compare-ur5 outputs/sweeps/compare-ur5-dt2
base: ../../ur5.yaml
set: {simulation.T: 5.0, simulation.t_settle: 2.5, simulation.iterations: 8, simulation.dt: 1.25e-5}
axes:
  controller:
    ailc_ffnn_g0.5: {controller: {kind: ailc_ffnn, adaptation: {gamma1: 0.5, gamma2: 0.5}}}
    ailc_ffnn_g1: {controller: {kind: ailc_ffnn, adaptation: {gamma1: 1.0, gamma2: 1.0}}}
    pd_ilc: {controller: {kind: pd_ilc, Kp: [104.5, 262.1, 85.08, 24.12, 25.32, 1.714], Kd: [18.81, 47.18, 15.31, 4.341, 4.558, 0.3085], tau_d: 0.005, Lp: [62.71, 157.3, 51.05, 14.47, 15.19, 1.028], Ld: [0.9406, 2.359, 0.7657, 0.217, 0.2279, 0.01542]}}
  scenario:
    nominal: {}
    noise:   {measurement: {noise: {sigma: 1.0e-3}, quantization: {counts_per_rev: 65536}}}
    payload: {plant: {payload: {mass: 2.0, from_iteration: 5}}}
iterations_to: 1.0e-3
output: ../../../outputs/sweeps/compare-ur5-dt2
