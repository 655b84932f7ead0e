# The heading of each multirotor is free (Sec. III-C: "it may be interesting in the future to
# optimize it"): the radial heading of SPEC §2 against the heading that maximises each
# multirotor's tension bound, over the drum radius of Fig. 6.
name: yaw-policy
description: >-
  Capacity margin of the Table II VACTS against the drum radius for two yaw policies:
  radial (each multirotor heads along its cable's azimuth) and optimal (the heading that
  maximises the multirotor's upper tension bound), cables at 50° inclination.
system: ../configs/vacts_table2.yaml
set:
  'cables[*].inclination': 50
sweep:
  'quadrotors[*].winches[0].drum_radius': {linspace: [0.005, 0.05, 19]}
  'quadrotors[*].yaw': [radial, optimal]
compare: [vacts]
metrics: [capacity_margin, tension_bounds, limits]
plots:
  - type: line
    x: 'quadrotors[*].winches[0].drum_radius'
    y: capacity_margin
    hue: 'quadrotors[*].yaw'
    mark: optimum
    title: Capacity margin against drum radius, radial and optimal yaw
