# The resize experiment of studies/resize.yaml with cable 1's servo at the FS5106R's 4.8 V
# speed (0.18 s/60° instead of 0.16 s/60° at 6 V): its 70 % clip at the hover tension,
# 73.5 mm/s, is below the quintic's 75 mm/s peak, so cable 1 saturates and lags, as the
# paper's Fig. 12 shows for its cable 1.  An assumption about the hardware (the paper does not
# say why only cable 1 saturated), not a fit: run it with vacts simulate (not in make demo).
name: resize-weak-servo
description: >-
  studies/resize.yaml with cable 1's winch servo at its 4.8 V no-load speed (5.82 rad/s):
  the one cable whose 70 % limit is below the quintic's peak speed.
system: ../../configs/prototype.yaml
set: {'quadrotors[0].winches[0].no_load_speed': 5.818}
maneuver:
  duration: 40.0
  settle: 5.0
  segments:
    - {at: 0,  hold: 5}
    - {at: 5,  to: {'cables[*].length': 1.4}, duration: 10}
    - {at: 20, hold: 5}
    - {at: 25, to: {'cables[*].length': 1.0}, duration: 10}
controller: {rate: 50, attitude_rate: 200, natural_frequency: 2.0, damping: 1.0, winch_gain: 2.0,
             winch_limit: 0.7}
disturbances: {external_force: null, mass_error: 0.0, measurement_noise: null, seed: 1}
integrator: {method: RK45, rtol: 1e-6, atol: 1e-9}
reference:
  label: "Li et al. 2020, Sec. V (hardware: MoCap, real servos, wind)"
  payload_error_mean_cm: [1.90, 9.41, 10.67]
  payload_error_std_cm: [3.15, 3.24, 3.29]
  cable_error_mean_cm: [-2.25, 0.24, 0.10]
  cable_error_std_cm: [3.09, 0.73, 0.23]
