# Capacity margin against the cable inclination for the ACTS and the VACTS of Table II
# (paper IV-B: the ACTS optimum is at 50°, the VACTS optimum moves).
name: inclination
description: >-
  Capacity margin of the Table II ACTS and VACTS (20 mm drums) against the cable
  inclination, 5° to 85° in 1° steps. The paper reports the ACTS optimum at 50°; embedding
  winches lowers the margin and moves the optimal inclination (Sec. IV-B).
system: ../configs/vacts_table2.yaml
sweep:
  'cables[*].inclination': {linspace: [5, 85, 81]}
compare: [acts, vacts]
metrics: [capacity_margin, tension_bounds, thrust_windows, limits]
designs:
  - {label: best, select: best}
plots:
  - type: line
    x: 'cables[*].inclination'
    y: capacity_margin
    hue: architecture
    mark: optimum
    reference: {x: 50, label: "paper: ACTS optimum 50°"}
    title: Capacity margin against inclination, ACTS vs VACTS
  - type: line
    x: 'cables[*].inclination'
    y: 'tension_max[0]'
    hue: architecture
    title: Upper tension bound of cable 1 against inclination
  - {type: spaces, design: best}
