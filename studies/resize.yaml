# The resize experiment of Sec. V (Figs. 11-12): the prototype hovers, its three cables go
# from 1.0 m to 1.4 m and back on fifth-order polynomials while the payload is held still.
name: resize
description: >-
  Paper Sec. V, Figs. 11-12: the 670 g prototype resizes while hovering (cable lengths
  1.0 -> 1.4 -> 1.0 m on rest-to-rest quintics, payload and cable directions held), under
  the centralized controller of eqs. 30-31 (50 Hz) and an attitude loop at 200 Hz.
system: ../configs/prototype.yaml
maneuver:
  duration: 40.0
  settle: 5.0                     # hover 5 s before t = 0 (the paper: "takes off, then hovers")
  segments:                       # piecewise quintic (rest-to-rest) or hold
    - {at: 0,  hold: 5}
    - {at: 5,  to: {'cables[*].length': 1.4}, duration: 10}
    - {at: 20, hold: 5}
    - {at: 25, to: {'cables[*].length': 1.0}, duration: 10}
controller: {rate: 50, attitude_rate: 200, natural_frequency: 2.0, damping: 1.0, winch_gain: 2.0,
             winch_limit: 0.7}
disturbances: {external_force: null, mass_error: 0.0, measurement_noise: null, seed: 1}
integrator: {method: RK45, rtol: 1e-6, atol: 1e-9}
reference:                        # what the paper measured on the hardware (Sec. V)
  label: "Li et al. 2020, Sec. V (hardware: MoCap, real servos, wind)"
  payload_error_mean_cm: [1.90, 9.41, 10.67]
  payload_error_std_cm: [3.15, 3.24, 3.29]
  cable_error_mean_cm: [-2.25, 0.24, 0.10]
  cable_error_std_cm: [3.09, 0.73, 0.23]
