# Three quadrotors with two winches each (s_j = 2, as the VACTS sketch of Fig. 1) hold a
# 0.8 kg rigid platform by six cables: each multirotor's pair of tensions is a 2-D set, so
# the available wrench set is a general polytope (qhull path, one design at a time).
architecture: vacts
gravity: 9.81
payload:
  type: rigid_body
  mass: 0.8
  com: [0, 0, -0.03]
  inertia: [[0.04, 0, 0], [0, 0.04, 0], [0, 0, 0.07]]
  orientation: [0, 0, 0]
  attachments:
    - [0.25, 0.0, 0.0]
    - [-0.125, 0.2165, 0.0]
    - [-0.125, -0.2165, 0.0]
tension_min: 0.0
quadrotors:
  - &quad
    mass: 1.05
    com: [0, 0, -0.02]
    layout: plus
    arm_length: 0.17
    thrust_max: 4.5
    yaw: radial
    winches:
      - {mass: 0.15, drum_radius: 0.01, offset: [0, 0.04, 0], rot_z: 0, exit: guide,
         guide_point: [0, 0.04, -0.05], torque_max: 0.5886}
      - {mass: 0.15, drum_radius: 0.01, offset: [0, -0.04, 0], rot_z: 0, exit: guide,
         guide_point: [0, -0.04, -0.05], torque_max: 0.5886}
  - *quad
  - *quad
cables:
  - {quadrotor: 0, winch: 0, azimuth: 30, inclination: 30, length: 1.0, attachment: 0}
  - {quadrotor: 0, winch: 1, azimuth: 90, inclination: 30, length: 1.0, attachment: 1}
  - {quadrotor: 1, winch: 0, azimuth: 150, inclination: 30, length: 1.0, attachment: 1}
  - {quadrotor: 1, winch: 1, azimuth: 210, inclination: 30, length: 1.0, attachment: 2}
  - {quadrotor: 2, winch: 0, azimuth: 270, inclination: 30, length: 1.0, attachment: 2}
  - {quadrotor: 2, winch: 1, azimuth: 330, inclination: 30, length: 1.0, attachment: 0}
task: {external_wrench: null}
moment_scale: 0.25
