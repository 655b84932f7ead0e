# ACTS twin of Table II: the same system without winches (cables through each quadrotor COM).
# The arm length is not given in the paper: 0.17 m is assumed.
architecture: acts
gravity: 9.81
payload: {type: point_mass, mass: 1.0}
tension_min: 0.0
quadrotors:
  - &quad
    mass: 1.05              # m_q, kg
    com: [0, 0, -0.02]      # jx_Q, m
    layout: plus
    arm_length: 0.17        # assumed (not in the paper)
    kf: 3.55e-6             # N s^2 / rad^2
    km: 5.4e-8              # N m s^2 / rad^2
    thrust_min: 0.0         # per propeller, N
    thrust_max: 4.5         # per propeller, N
    yaw: radial
    winches:
      - {mass: 0.15, drum_radius: 0.02, offset: [0, 0, 0], rot_z: 0, exit: drum,
         exit_offset: 0.02, guide_point: [0, 0, -0.064], wind: 1, torque_max: 0.5886}
  - *quad
  - *quad
cables:
  - {quadrotor: 0, winch: 0, azimuth: 0, inclination: 50, length: 1.0, attachment: 0}
  - {quadrotor: 1, winch: 0, azimuth: 120, inclination: 50, length: 1.0, attachment: 0}
  - {quadrotor: 2, winch: 0, azimuth: -120, inclination: 50, length: 1.0, attachment: 0}
task: {external_wrench: null}
moment_scale: 1.0
