# The VACTS prototype of Sec. V: three Crazy2fly quadrotors with an FS5106R servo winch each,
# a 670 g point mass; the cable leaves through the guide hole at jx_I = [0, 0, -6.4] cm.
architecture: vacts
gravity: 9.81
payload: {type: point_mass, mass: 0.67}
tension_min: 0.0
quadrotors:
  - &quad
    mass: 1.05
    com: [0, 0, -0.02]
    layout: x
    arm_length: 0.17        # assumed (not in the paper)
    kf: 3.55e-6
    km: 5.4e-8
    thrust_min: 0.0
    thrust_max: 4.5
    yaw: radial
    winches:
      - {mass: 0.15, drum_radius: 0.02, offset: [0, 0, -0.04], rot_z: 0, exit: guide,
         exit_offset: 0.0, guide_point: [0, 0, -0.064], wind: 1, torque_max: 0.5886}
  - *quad
  - *quad
cables:
  - {quadrotor: 0, winch: 0, azimuth: 0, inclination: 40, length: 1.0, attachment: 0}
  - {quadrotor: 1, winch: 0, azimuth: 120, inclination: 40, length: 1.0, attachment: 0}
  - {quadrotor: 2, winch: 0, azimuth: -120, inclination: 40, length: 1.0, attachment: 0}
task: {external_wrench: null}
moment_scale: 1.0
