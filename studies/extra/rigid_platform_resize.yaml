# A 6-DOF VACTS in closed loop: six quadrotors, one drum winch each, hold the 2 kg platform of
# configs/rigid_body_6.yaml by six cables.  The formation grows (cables 1.0 -> 1.2 m), the
# platform tilts 5 degrees about x and turns 10 degrees about z, and everything comes back.
# Cable angles are in the platform's frame (eq. 1): with them held, tilting or turning the
# platform carries the whole formation with it.  Not in make demo (about 10 s of simulation
# on this 2-core machine).
name: rigid-platform-resize
description: >-
  configs/rigid_body_6.yaml (2 kg platform, six quadrotors with drum winches) under eq. 30 on
  the full task state: the cables lengthen 1.0 -> 1.2 m, the platform rolls 5 deg and yaws
  10 deg, then everything returns, with the platform's position held.
system: ../../configs/rigid_body_6.yaml
maneuver:
  duration: 30.0
  settle: 3.0
  segments:                       # rest-to-rest quintics; 0.2 m in 10 s peaks at 37.5 mm/s
    - {at: 0,  hold: 1}
    - {at: 1,  to: {'cables[*].length': 1.2}, duration: 10}
    - {at: 12, to: {'payload.orientation': [5.0, 0.0, 10.0]}, duration: 5}
    - {at: 17, hold: 2}
    - {at: 19, to: {'payload.orientation': [0.0, 0.0, 0.0], 'cables[*].length': 1.0},
       duration: 10}
controller: {rate: 50, attitude_rate: 200, natural_frequency: 2.0, damping: 1.0, winch_gain: 2.0,
             winch_limit: 0.7, moment_feedforward: true}
disturbances: {external_force: null, mass_error: 0.0, measurement_noise: null, seed: 1}
integrator: {method: RK45, rtol: 1e-6, atol: 1e-9}
