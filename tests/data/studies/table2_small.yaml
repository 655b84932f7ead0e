name: table2-small
description: Table II VACTS, 2 x 3 sweep, ACTS vs VACTS
system: ../../../configs/vacts_table2.yaml
set: {'cables[*].length': 1.0}
sweep:
  'quadrotors[*].winches[0].drum_radius': [0.01, 0.03]
  'cables[*].inclination': {linspace: [40, 60, 3]}
compare: [acts, vacts]
metrics: [capacity_margin, tension_bounds, limits, manipulability]
designs:
  - {label: best, select: best}
  - {label: nominal, at: {'cables[*].inclination': 51}}
