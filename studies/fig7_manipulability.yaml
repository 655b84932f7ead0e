# Paper Fig. 7: reciprocal manipulability 1/w_s (eqs. 34-35) of the ACTS and the VACTS
# against the cable inclination ("the lower, the better").
name: fig7-manipulability
description: >-
  Reciprocal of the manipulability index 1/w_s (eqs. 34-35) of the ACTS and the VACTS
  with three multirotors and a point mass, against the cable inclination (paper Fig. 7:
  the lower, the better).
system: ../configs/vacts_table2.yaml
sweep:
  'cables[*].inclination': {linspace: [5, 85, 81]}
compare: [acts, vacts]
metrics: [capacity_margin, manipulability, reciprocal_manipulability]
plots:
  - type: line
    x: 'cables[*].inclination'
    y: reciprocal_manipulability
    hue: architecture
    title: Reciprocal manipulability 1/w_s of ACTS and VACTS (paper Fig. 7)
