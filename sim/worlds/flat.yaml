# Flat ground, upstream's friction 0.5, the robot standing at the origin. Units SI.
ground_friction: 0.5
boxes: []
contact:
  normal_stiffness_n_per_m: 5.0e4
  normal_damping_n_s_per_m: 300.0
  tangential_stiffness_n_per_m: 2.0e4
  tangential_damping_n_s_per_m: 100.0
initial:
  posture: standing      # lying | standing
  x_m: 0.0
  y_m: 0.0
  yaw_rad: 0.0
  # height_m: 0.28       # trunk origin height; absent = lowest point just touching the ground
sensor_noise:            # standard deviations added to the published measurements; all off
  q_rad: 0.0
  qd_rad_s: 0.0
  position_m: 0.0
  velocity_m_s: 0.0
  rpy_rad: 0.0
  omega_rad_s: 0.0
  seed: 0
gravity_m_s2: [0.0, 0.0, -9.81]
physics_dt_s: 5.0e-4     # RK4 step; the control period must be a whole number of steps
step: adaptive           # adaptive: each pair of steps is one 2*physics_dt_s step (joint losses
                         # implicit) where the detected stiffness allows; fixed: always RK4 at
                         # physics_dt_s (docs/simulator.md, "Integrator")
