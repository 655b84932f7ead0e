# Capacity margin of the VACTS over drum radius × cable inclination, infeasible region marked.
name: heatmap-radius-inclination
description: >-
  Capacity margin of the Table II VACTS over the drum radius (5-50 mm) and the cable
  inclination (5-85°), winch at the multirotor centroid; the infeasible region (γ < 0) is
  hatched. Shows the drum-radius limit (paper IV-B (ii)) and how the optimal inclination
  moves with the drum.
system: ../configs/vacts_table2.yaml
sweep:
  'quadrotors[*].winches[0].drum_radius': {linspace: [0.005, 0.05, 19]}
  'cables[*].inclination': {linspace: [5, 85, 33]}
compare: [vacts]
metrics: [capacity_margin, tension_bounds, limits]
designs:
  - {label: best, select: best}
plots:
  - type: heatmap
    x: 'quadrotors[*].winches[0].drum_radius'
    y: 'cables[*].inclination'
    z: capacity_margin
    architecture: vacts
    title: Capacity margin over drum radius and inclination
  - type: line
    x: 'quadrotors[*].winches[0].drum_radius'
    y: capacity_margin
    mark: optimum
    title: Best capacity margin over all inclinations against drum radius
