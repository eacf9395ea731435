# yaml-language-server: $schema=../schemas/sweep.schema.json
# The comparison on the paper's arm (issue "Baselines, scenarios and comparisons"; spec B1-B5):
# 7 controller variants x 4 scenarios = 28 points, 10 iterations of the paper's T = 15 s at dt = 2.5e-5 s.
#
#   ailc sweep configs/compare/paper.yaml            # every core; --executor dask for a cluster
#   ailc report outputs/sweeps/compare-paper         # comparison table, bars, convergence per scenario
#
# Variants are partial configs merged into the base (configs/paper.yaml); a variant that names another
# controller kind replaces the base's controller block. Points that differ in kind are compared on the
# common metrics of B5. computed_torque is an oracle: it reads the true state and a model of the arm.
base: ../paper.yaml
axes:
  controller:
    ailc_ffnn_g0:   {controller: {kind: ailc_ffnn, adaptation: {gamma1: 0.0, gamma2: 0.0}}}
    ailc_ffnn_g0.5: {controller: {kind: ailc_ffnn, adaptation: {gamma1: 0.5, gamma2: 0.5}}}
    ailc_ffnn_g1:   {controller: {kind: ailc_ffnn, adaptation: {gamma1: 1.0, gamma2: 1.0}}}
    pd:             {controller: {kind: pd}}
    pd_ilc:         {controller: {kind: pd_ilc}}
    p_ilc:          {controller: {kind: p_ilc}}
    computed_torque: {controller: {kind: computed_torque}}
  scenario:
    nominal: {}
    noise:   {measurement: {noise: {sigma: 1.0e-3}, quantization: {counts_per_rev: 65536}}}
    payload: {plant: {payload: {mass: 2.0, from_iteration: 6}}}
    varying_disturbance:
      plant: {disturbance: {kind: iteration_varying, amplitude: [5.0, 2.0], frequency: [2.0, 3.0], spread: 0.5}}
iterations_to: 1.0e-3
output: ../../outputs/sweeps/compare-paper
