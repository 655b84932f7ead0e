# A one-second maneuver of the prototype for the command-line tests: the cables lengthen by
# 2 cm while the payload moves 1 cm, under every kind of disturbance.
name: short
description: test maneuver (1 s, disturbed)
system: ../../../configs/prototype.yaml
maneuver:
  duration: 1.0
  segments:
    - {at: 0.1, to: {'cables[*].length': 1.02, 'payload.position[0]': 0.01}, duration: 0.8}
controller: {rate: 50, attitude_rate: 200}
disturbances:
  external_force: [[-0.2, 0.2], [-0.2, 0.2], [0.0, 0.0]]
  mass_error: 0.05
  measurement_noise: {position: 0.001, velocity: 0.005}
  seed: 11
integrator: {batch: 1}
reference:
  label: made-up reference numbers (test)
  payload_error_mean_cm: [1.0, 2.0, 3.0]
  payload_error_std_cm: [0.1, 0.2, 0.3]
