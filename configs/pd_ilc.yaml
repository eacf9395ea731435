# yaml-language-server: $schema=schemas/experiment.schema.json
# PD-type (Arimoto) iterative learning control with a zero-phase Q filter
# (controller.kind: pd_ilc; baselines spec B2, docs/baselines.md), on the paper's
# arm, reference and initial conditions (the same as configs/paper.yaml).
#   tau_j = uff_j + Kp e_m + Kd ed             (the PD feedback of configs/pd.yaml)
#   uff_(j+1) = Q[uff_j + Lp e_m,j + Ld ed_j]  (between trials, on the profile grid)
# Lp = [60, 30], Ld = [3, 0.15], Q = 2nd-order Butterworth at 20 Hz run forwards and
# backwards: B2's defaults for this arm, written out.
# What it shows: the settled error (t >= 5 s) falls at every iteration, joint 1 from
# 0.11 to 0.0094 rad and joint 2 from 0.020 to 0.0015 rad over the 10 iterations
# (B2's independent implementation: 0.0085 and 0.0014 at iteration 12).
# ailc validate reports rho = 1.02 at 1.5 Hz on joint 1: the sufficient condition
# rho < 1 is missed narrowly, so convergence is not guaranteed (B2 reports a slow
# drift upwards after about 19 iterations). ailc report draws uff_j(t) per joint.
name: pd_ilc
plant: {kind: two_link_planar, m1: 10.0, m2: 5.0, l1: 1.0, l2: 0.5, lc1: 0.5, lc2: 0.25, I1: 0.83, I2: 0.3, gravity: 0.0}
reference: {kind: sinusoid, amplitude: [1.0, 1.0], frequency: [1.0, 1.0], phase: [0.0, 0.0], offset: [0.0, 0.0]}
initial_conditions:
  positions: [[0.05, 0.3], [0.25, 0.8], [0.14, 0.6], [0.09, 0.4], [-0.1, 0.5]]
  then: repeat_last
  velocity: zero
controller:
  kind: pd_ilc
  Kp: 100.0
  Kd: [60.0, 20.0]
  velocity: dirty_derivative
  tau_d: 0.005
  Lp: [60.0, 30.0]
  Ld: [3.0, 0.15]
  lead: 0
  q_order: 2
  q_cutoff: 20.0
simulation: {T: 15.0, dt: 2.5e-5, record_dt: 1.0e-3, iterations: 10, t_settle: 5.0}
output: {path: outputs/pd_ilc.h5}
