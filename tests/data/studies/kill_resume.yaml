# Many small chunks: killed with SIGKILL mid-way and resumed in tests/test_runner.py.
name: kill-resume
system: ../../../configs/vacts_table2.yaml
sweep:
  'cables[*].inclination': {linspace: [35, 65, 31]}
  'quadrotors[*].winches[0].drum_radius': {linspace: [0.005, 0.05, 4]}
  'quadrotors[*].winches[0].rot_z': [0, 45]
compare: [acts, vacts]
metrics: [capacity_margin, tension_bounds, limits]
chunk_size: 10
