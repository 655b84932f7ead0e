# Grid-expansion fixture: a zip group, a wildcard and a concrete path, a range and a vector leaf.
name: grid-expansion
description: zip + wildcard + range + vector axes (hand-checked in tests/test_study.py)
system: ../../../configs/vacts_table2.yaml
set: {'quadrotors[*].thrust_max': 5.0}
sweep:
  'cables[*].inclination': [40, 50, 60]
  'quadrotors[1].winches[0].drum_radius': {range: [0.01, 0.031, 0.01]}
  'cables[0].azimuth': [0, 10, 20]
  'quadrotors[*].winches[0].offset': [[0, 0, 0], [0.02, 0, -0.01]]
zip: [['cables[*].inclination', 'cables[0].azimuth']]
compare: [vacts]
metrics: [capacity_margin]
