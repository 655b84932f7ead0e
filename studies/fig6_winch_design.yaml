# Paper Fig. 6: capacity margin against drum radius for several winch mountings
# (offset of the winch frame in the multirotor frame, rotation RotZ about z), at 50°.
name: fig6-winch-design
description: >-
  Capacity margin of the Table II VACTS against the drum radius, one curve per winch
  mounting (offset of the winch frame and its rotation RotZ about the multirotor z axis),
  cables at 50° inclination, cable exit 2 cm along the drum (paper Fig. 6).
system: ../configs/vacts_table2.yaml
set:
  'cables[*].inclination': 50
sweep:
  'quadrotors[*].winches[0].drum_radius': {linspace: [0.005, 0.05, 46]}
  'quadrotors[*].winches[0].offset': [[0, 0, 0], [0.02, 0, 0], [0, 0, -0.02]]
  'quadrotors[*].winches[0].rot_z': [0, 90]
compare: [vacts]
metrics: [capacity_margin, tension_bounds, thrust_windows, limits]
designs:
  - {label: best, select: best}
plots:
  - type: line
    x: 'quadrotors[*].winches[0].drum_radius'
    y: capacity_margin
    hue: ['quadrotors[*].winches[0].offset', 'quadrotors[*].winches[0].rot_z']
    reference: {x: 0.02, label: "paper: drum radius ≤ 2 cm advised"}
    title: Capacity margin against drum radius per winch mounting (paper Fig. 6)
  - type: line
    x: 'quadrotors[*].winches[0].drum_radius'
    y: 'tension_max[0]'
    hue: ['quadrotors[*].winches[0].offset', 'quadrotors[*].winches[0].rot_z']
    title: Upper tension bound of cable 1 against drum radius
  - {type: spaces, design: best}
