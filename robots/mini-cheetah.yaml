# The MIT Mini Cheetah as Cheetah-Software models it (common/include/Dynamics/MiniCheetah.h,
# ActuatorModel.h, the 17/17/26 N m clamp of the leg controller). SI units; frames in the names.
# Leg-link numbers are for the left legs; right legs mirror y. Copy and edit to describe your robot:
# every field is required and checked when loaded.
name: mini-cheetah

# Lumped single rigid body used by the planner: the whole robot's mass. Its inertia is the
# multibody's with the joints locked at stand_q_rad, computed from the links below (upstream's
# convex MPC uses diag 0.07, 0.26, 0.242, which under-counts the legs); give
# `inertia_body_diag_kg_m2: [Ixx, Iyy, Izz]` here to plan with another.
srb:
  mass_kg: 8.912            # = multibody total: 3.3 + 4 * (0.54 + 0.634 + 0.064 + 3 * 0.055)

body:
  mass_kg: 3.3
  com_link_m: [0.0, 0.0, 0.0]
  inertia_com_kg_m2:
    - [0.011253, 0.0, 0.0]
    - [0.0, 0.036203, 0.0]
    - [0.0, 0.0, 0.042673]
body_size_m: [0.38, 0.098, 0.10]

legs:
  abad_link_m: 0.062
  hip_link_m: 0.209
  knee_link_m: 0.195
  knee_offset_y_m: 0.004
  abad_pivot_body_m: [0.19, 0.049, 0.0]
  abad_rotor_body_m: [0.125, 0.049, 0.0]
  hip_rotor_abad_m: [0.0, 0.04, 0.0]
  knee_rotor_thigh_m: [0.0, 0.0, 0.0]
  foot_radius_m: 0.0

abad_link:
  mass_kg: 0.54
  com_link_m: [0.0, 0.036, 0.0]
  inertia_com_kg_m2:
    - [381.0e-6, 58.0e-6, 0.45e-6]
    - [58.0e-6, 560.0e-6, 0.95e-6]
    - [0.45e-6, 0.95e-6, 444.0e-6]
hip_link:
  mass_kg: 0.634
  com_link_m: [0.0, 0.016, -0.02]
  inertia_com_kg_m2:
    - [1983.0e-6, 245.0e-6, 13.0e-6]
    - [245.0e-6, 2103.0e-6, 1.5e-6]
    - [13.0e-6, 1.5e-6, 408.0e-6]
knee_link:
  mass_kg: 0.064
  com_link_m: [0.0, 0.0, -0.061]
  inertia_com_kg_m2:
    - [6.0e-6, 0.0, 0.0]
    - [0.0, 248.0e-6, 0.0]
    - [0.0, 0.0, 6.0e-6]

rotors:
  mass_kg: 0.055
  inertia_diag_kg_m2: [33.0e-6, 33.0e-6, 63.0e-6]
  gear_ratio: [6.0, 6.0, 9.33]

motor:
  kt_n_m_per_a: 0.05
  resistance_ohm: 0.173
  battery_voltage_v: 24.0
  motor_tau_max_n_m: 3.0
  joint_damping_n_m_s: 0.01
  joint_dry_friction_n_m: 0.2

joints:
  # Cheetah-Software states no joint limits. These are the envelope of upstream's mc_flip.dat and
  # front_jump_data.dat (hip -3.14..1.15, knee 0.48..2.65 rad) with a margin. front_jump_pitchup_v2.dat
  # is outside them on purpose: it swings the front knee through zero to -0.53 rad (frame 464) and
  # the front hip to +2.2 rad; edit a copy of this file to replay it.
  q_min_rad: [-1.2, -3.8, 0.45]
  q_max_rad: [1.2, 2.6, 2.8]
  # No-load joint speed of the drive model: V / (2 kt gear) = 24 / (2 * 0.05 * gear).
  qd_max_rad_s: [40.0, 40.0, 25.7]
  tau_max_n_m: [17.0, 17.0, 26.0]

stand_q_rad: [0.0, -0.8, 1.6]
