# yaml-language-server: $schema=../configs/schemas/sweep.schema.json
# Issue 22's small-point target: 2,000 points of T = 0.2 s, one iteration each, in at most 60 s on a
# 2-core machine with store: metrics (docs/sweep.md, "Small points"). Measure it with
#   rm -rf outputs/sweeps/small-points && /usr/bin/time -v ailc sweep benchmarks/small_points.yaml
base: ../configs/paper.yaml
set: {simulation.T: 0.2, simulation.t_settle: 0.1, simulation.iterations: 1}
sample:
  n: 2000
  seed: 1
  method: random
  params:
    controller.lam: {uniform: [5.0, 15.0]}
store: metrics
output: ../outputs/sweeps/small-points
