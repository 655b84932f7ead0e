# 4800 design points x [acts, vacts] in 24 chunks of 200 (--chunk-size 200): killed with
# SIGKILL at random moments and resumed in tests/test_kill_resume.py.
name: kill-sweep
system: ../../../configs/vacts_table2.yaml
sweep:
  'cables[*].inclination': {linspace: [35, 65, 30]}
  'quadrotors[*].winches[0].drum_radius': {linspace: [0.005, 0.05, 20]}
  'quadrotors[*].winches[0].rot_z': {linspace: [0, 90, 8]}
compare: [acts, vacts]
metrics: [capacity_margin, tension_bounds, limits]
designs:
  - {label: best, select: best}
