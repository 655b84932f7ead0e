# A 6-DOF VACTS: six quadrotors (one drum winch each) hold a 2 kg rigid platform by six
# cables attached in pairs to a triangle of radius 0.3 m (FlyCrane-like geometry).
architecture: vacts
gravity: 9.81
payload:
  type: rigid_body
  mass: 2.0
  com: [0, 0, -0.05]
  inertia: [[0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.09]]
  orientation: [0, 0, 0]
  attachments:
    - [0.3, 0.0, 0.0]
    - [-0.15, 0.2598, 0.0]
    - [-0.15, -0.2598, 0.0]
tension_min: 0.0
quadrotors:
  - &quad
    mass: 1.05
    com: [0, 0, -0.02]
    layout: plus
    arm_length: 0.17
    kf: 3.55e-6
    km: 5.4e-8
    thrust_min: 0.0
    thrust_max: 4.5
    yaw: radial
    winches:
      - {mass: 0.15, drum_radius: 0.01, offset: [0, 0, 0], rot_z: 90, exit: drum,
         exit_offset: 0.0, guide_point: [0, 0, -0.064], wind: 1, torque_max: 0.5886}
  - *quad
  - *quad
  - *quad
  - *quad
  - *quad
cables:
  - {quadrotor: 0, azimuth: 40, inclination: 40, length: 1.0, attachment: 0}
  - {quadrotor: 1, azimuth: 80, inclination: 40, length: 1.0, attachment: 1}
  - {quadrotor: 2, azimuth: 160, inclination: 40, length: 1.0, attachment: 1}
  - {quadrotor: 3, azimuth: 200, inclination: 40, length: 1.0, attachment: 2}
  - {quadrotor: 4, azimuth: 280, inclination: 40, length: 1.0, attachment: 2}
  - {quadrotor: 5, azimuth: 320, inclination: 40, length: 1.0, attachment: 0}
task: {external_wrench: null}
moment_scale: 0.3
