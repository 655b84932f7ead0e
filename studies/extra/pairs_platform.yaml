# Two cables on each multirotor (s_j = 2): three quadrotors with two winches each hold the
# 0.8 kg platform of configs/pairs_rigid_body.yaml by six cables.  A multirotor's pose sets
# both of its cables' directions and lengths, so the config's cable angles (a design of the
# wrench analysis) are replaced at the start by those of the multirotors placed at the mean
# of their cables' ends (SPEC §5) at their rest attitudes; the cables of a pair are not
# targets.  The platform rises 10 cm, turns 10 degrees about z and comes back.  Not in make
# demo (its γ along the trajectory goes through the general-polytope path: about 6 ms an
# instant on this 2-core machine, 3.16 s over 501 instants).
name: pairs-platform
description: >-
  configs/pairs_rigid_body.yaml (0.8 kg platform, three quadrotors with two winches each)
  under eq. 30 on the full task state: the platform rises 10 cm and yaws 10 deg, then
  returns.
system: ../../configs/pairs_rigid_body.yaml
maneuver:
  duration: 10.0
  settle: 2.0
  segments:
    - {at: 0.5, to: {'payload.position[2]': 0.1, 'payload.orientation[2]': 10.0}, duration: 4}
    - {at: 5.5, to: {'payload.position[2]': 0.0, 'payload.orientation[2]': 0.0}, duration: 4}
controller: {rate: 50, attitude_rate: 200, natural_frequency: 2.0, damping: 1.0, winch_gain: 2.0,
             winch_limit: 0.7, moment_feedforward: true}
disturbances: {external_force: null, mass_error: 0.0, measurement_noise: null, seed: 1}
integrator: {method: RK45, rtol: 1e-6, atol: 1e-9}
