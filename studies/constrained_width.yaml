# The paper's central claim (Sec. IV-B (ii)), measured: in a space of limited width the ACTS
# cannot reach its optimal inclination, while the VACTS shortens its cables.  One
# optimisation per space, architecture and drum radius (docs/STUDIES.md, "Optimisation
# studies"); the report says where each architecture keeps the larger best margin γ*.
name: constrained-width
description: >-
  Best admissible capacity margin γ* of the Table II ACTS (1 m cables) and VACTS (one
  cable length for its three cables, free within 0.3-1.5 m), each optimised over its three
  inclinations and three azimuths (which include the formation's heading), in corridors 0.8-3 m wide and in
  tunnels of the same widths under a ceiling 0.4-1.5 m above the payload, with 0.25 m
  multirotor spheres 0.1 m apart; with the paper's 20 mm drums and with 5 mm drums.
system: ../configs/vacts_table2.yaml
set:
  environment.bounds.y: [-1.5, 1.5]
  environment.bounds.z: [null, 100]   # a ceiling 100 m up is never reached: the corridor
  environment.clearance: 0.1
sweep:
  'environment.bounds.y[0]': {linspace: [-0.4, -1.5, 12]}
  'environment.bounds.y[1]': {linspace: [0.4, 1.5, 12]}
  'environment.bounds.z[1]': [0.4, 0.6, 0.8, 1.0, 1.5, 100]
  'quadrotors[*].winches[0].drum_radius': [0.02, 0.005]
zip: [['environment.bounds.y[0]', 'environment.bounds.y[1]']]
compare: [acts, vacts]
optimize:
  variables:
    'cables[0].inclination': {bounds: [5, 85]}
    'cables[1].inclination': {bounds: [5, 85]}
    'cables[2].inclination': {bounds: [5, 85]}
    'cables[0].azimuth': {bounds: [-180, 180]}
    'cables[1].azimuth': {bounds: [-180, 180]}
    'cables[2].azimuth': {bounds: [-180, 180]}
  variables_by_architecture:   # the ACTS keeps its 1 m cables; the VACTS reshapes
    vacts: {'cables[*].length': {bounds: [0.3, 1.5]}}   # one length for the three cables
  objectives: [{metric: capacity_margin, sense: max}]
  constraints: [{metric: fits, eq: true}]
  method: de
  budget: 3000
  population: 5
  seed: 12
  fronts:
    - label: free-20mm
      set: {environment.bounds.y: [null, null], environment.bounds.z: [null, null]}
      objectives: [{metric: capacity_margin, sense: max}, {metric: width_y, sense: min}]
      constraints: [{metric: capacity_margin, ge: 0}]   # designs that hold the payload
      budget: 6000
    - label: free-5mm
      set:
        environment.bounds.y: [null, null]
        environment.bounds.z: [null, null]
        'quadrotors[*].winches[0].drum_radius': 0.005
      objectives: [{metric: capacity_margin, sense: max}, {metric: width_y, sense: min}]
      budget: 6000
      constraints: [{metric: capacity_margin, ge: 0}]
