# A text axis (winch exit model) crossed with a numeric one: the runner groups points by exit.
name: text-axes
system: ../../../configs/vacts_table2.yaml
sweep:
  'cables[*].inclination': [45, 50, 55]
  'quadrotors[*].winches[0].exit': [drum, guide]
compare: [acts, vacts]
metrics: [capacity_margin, tension_bounds, limits]
chunk_size: 4
