# yaml-language-server: $schema=../../configs/schemas/experiment.schema.json
# A controller of your own, from the command line (docs/extending.md, "Your own controller, step by step"):
# pid.py, beside this file, defines controller kind 'pid' and registers it; 'plugins:' has ailc load it
# before the config is validated. Loading a plugin runs its code: name only files you trust.
#   ailc validate pid.yaml    (says that it ran pid.py)
#   ailc run pid.yaml -o pid.h5
#   ailc sweep pid.yaml --grid controller.ki=0,300 -o pid-sweep
# The paper's arm (two_link_planar, horizontal) moves 0.5 rad on each joint in 1 s and holds it against a
# constant disturbance torque d = [20, 5] N m (plant.disturbance, added to the torque). PD (ki = 0) holds
# it off by -d / kp = [-0.067, -0.017] rad; the integral term removes that error (about 1e-5 rad at 8 s).
name: pid
plugins: [pid.py]
plant: {kind: two_link_planar, disturbance: {kind: step, amplitude: [20.0, 5.0], t0: 0.0}}
reference: {kind: min_jerk, start: 0.0, goal: 0.5, duration: 1.0}
initial_conditions: {positions: [[0.0, 0.0]], then: repeat_last, velocity: zero}
controller: {kind: pid, kp: 300.0, ki: 300.0, kd: 100.0, tf: 0.005}
simulation: {T: 8.0, dt: 1.0e-4, record_dt: 1.0e-3, iterations: 1, t_settle: 4.0}
