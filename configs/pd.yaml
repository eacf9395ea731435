# yaml-language-server: $schema=schemas/experiment.schema.json
# PD feedback, no learning (controller.kind: pd; baselines spec B1, docs/baselines.md):
# the floor that a learning controller must beat, on the paper's arm, reference
# and initial conditions (the same as configs/paper.yaml).
#   tau = Kp e_m + Kd ed,  ed = dirty derivative of e_m (tau_d = 5 ms, no kick at t = 0)
# Kp = 100, Kd = [60, 20] are B1's defaults for this arm (joint 1 damped at about 0.9);
# written out here, since on any other arm they must be given.
# What it shows: the settled error (t >= 5 s) is the same at every iteration, about
# 0.11 rad on joint 1 and 0.020 rad on joint 2 (= pd_ilc's iteration 1): nothing is learned.
# velocity: measured makes it an oracle (it reads the true q'): ailc validate says so.
name: pd
plant: {kind: two_link_planar, m1: 10.0, m2: 5.0, l1: 1.0, l2: 0.5, lc1: 0.5, lc2: 0.25, I1: 0.83, I2: 0.3, gravity: 0.0}
reference: {kind: sinusoid, amplitude: [1.0, 1.0], frequency: [1.0, 1.0], phase: [0.0, 0.0], offset: [0.0, 0.0]}
initial_conditions:
  positions: [[0.05, 0.3], [0.25, 0.8], [0.14, 0.6], [0.09, 0.4], [-0.1, 0.5]]
  then: repeat_last
  velocity: zero
controller: {kind: pd, Kp: 100.0, Kd: [60.0, 20.0], velocity: dirty_derivative, tau_d: 0.005}
simulation: {T: 15.0, dt: 2.5e-5, record_dt: 1.0e-3, iterations: 10, t_settle: 5.0}
output: {path: outputs/pd.h5}
