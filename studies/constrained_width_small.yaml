# What would let the VACTS win in a corridor (the companion of constrained_width.yaml):
# smaller multirotors.  The narrowest formation is set by the spheres and their clearance,
# not by the cables: with 0.25 m spheres 0.1 m apart the ACTS's 1 m cables still lean 20°
# at the narrowest, where the ACTS keeps more margin than the VACTS; with 0.12 m spheres
# 0.05 m apart the formation can close until those cables are nearly vertical.
name: constrained-width-small
description: >-
  The corridors of constrained-width (no ceiling) with smaller multirotors: spheres of
  0.12 m radius, 0.05 m apart (the Table II masses and thrusts unchanged), corridors
  0.3-2 m wide; ACTS (1 m cables) against VACTS (one length for its three cables,
  0.3-1.5 m), 20 mm and 5 mm drums.
system: ../configs/vacts_table2.yaml
set:
  environment.bounds.y: [-1.0, 1.0]
  environment.clearance: 0.05
  'quadrotors[*].radius': 0.12
sweep:
  'environment.bounds.y[0]': {linspace: [-0.15, -1.0, 10]}
  'environment.bounds.y[1]': {linspace: [0.15, 1.0, 10]}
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
  variables_by_architecture:
    vacts: {'cables[*].length': {bounds: [0.3, 1.5]}}
  objectives: [{metric: capacity_margin, sense: max}]
  method: de
  budget: 3000
  population: 5
  seed: 12
