# A hurdle: a 2 cm thick, 1 m wide bar whose top is 30 cm above the ground, 0.45 m in front of
# the robot, modelled as a solid slab down to the ground (nothing may pass under it). Units SI.
ground_friction: 0.5
boxes:
  - name: bar
    min_m: [0.45, -0.5, 0.0]
    max_m: [0.47, 0.5, 0.30]
initial:
  posture: standing
  x_m: 0.0
  y_m: 0.0
  yaw_rad: 0.0
