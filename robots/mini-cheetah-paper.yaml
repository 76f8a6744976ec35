# The seed paper's modified Mini Cheetah (Song, Yue et al., table I): 10.4 kg, inertia
# diag(0.07, 0.26, 0.242), legs 0.072 / 0.211 / 0.2 m, joint torque raised to 24 N m.
# The paper gives only the lumped model. For the multibody simulator the leg links keep upstream's
# masses and inertias, and the trunk takes the rest of the 10.4 kg (10.4 - 4 * 1.403 = 4.788 kg)
# with upstream's trunk inertia scaled by the same mass ratio (4.788 / 3.3).
name: mini-cheetah-paper

# The paper's lumped inertia, diag(0.07, 0.26, 0.242), is not used: the planner takes the
# multibody's composite inertia at stand_q_rad (as for mini-cheetah).
srb:
  mass_kg: 10.4

body:
  mass_kg: 4.788
  com_link_m: [0.0, 0.0, 0.0]
  inertia_com_kg_m2:
    - [0.016327, 0.0, 0.0]
    - [0.0, 0.052527, 0.0]
    - [0.0, 0.0, 0.061914]
body_size_m: [0.38, 0.098, 0.10]

legs:
  abad_link_m: 0.072
  hip_link_m: 0.211
  knee_link_m: 0.2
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
  # 24 N m at the joint through the 6:1 gear.
  motor_tau_max_n_m: 4.0
  joint_damping_n_m_s: 0.01
  joint_dry_friction_n_m: 0.2

joints:
  q_min_rad: [-1.2, -3.8, 0.45]
  q_max_rad: [1.2, 2.6, 2.8]
  qd_max_rad_s: [40.0, 40.0, 25.7]
  tau_max_n_m: [24.0, 24.0, 24.0]

stand_q_rad: [0.0, -0.8, 1.6]
