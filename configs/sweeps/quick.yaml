# yaml-language-server: $schema=../schemas/sweep.schema.json
# A small sweep to try the tool in under a minute: the paper case on a 2 s
# horizon, 3 iterations, lam in {5, 10} times beta1 in {50, 500}: 4 points.
#
#   ailc sweep configs/sweeps/quick.yaml --workers 2
#   ailc report outputs/sweeps/quick
base: ../paper.yaml
set:
  simulation.T: 2.0
  simulation.t_settle: 1.0
  simulation.iterations: 3
grid:
  controller.lam: [5.0, 10.0]
  controller.adaptation.beta1: [50.0, 500.0]
output: ../../outputs/sweeps/quick
