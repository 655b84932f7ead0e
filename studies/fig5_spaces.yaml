# Paper Fig. 5: the four spaces of wrench analysis (propeller P, thrust H, tension T,
# available wrench set W_a with the capacity-margin ball) for one Table II design.
name: fig5-spaces
description: >-
  The four spaces of wrench analysis (paper Fig. 5) for the Table II system at 50°
  cable inclination with a 20 mm drum: propeller hypercube, thrust space, tension box and
  the available wrench set with the task wrench and its capacity-margin ball, for the
  ACTS and the VACTS.
system: ../configs/vacts_table2.yaml
set:
  'cables[*].inclination': 50
sweep:
  'quadrotors[*].winches[0].drum_radius': [0.02]
compare: [acts, vacts]
metrics: [capacity_margin, tension_bounds, thrust_windows, limits, manipulability, wrench_volume]
designs:
  - {label: nominal, at: {'quadrotors[*].winches[0].drum_radius': 0.02}}
plots:
  - {type: spaces, design: nominal, title: "Four spaces of the Table II design at 50°"}
