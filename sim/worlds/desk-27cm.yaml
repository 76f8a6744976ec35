# A 27 cm desk 0.45 m in front of the robot (desk top 0.75 m deep, 1.2 m wide), for jumping
# onto. The robot starts standing on the ground at the origin, facing +x. Units SI.
ground_friction: 0.5
boxes:
  - name: desk
    min_m: [0.45, -0.6, 0.0]
    max_m: [1.20, 0.6, 0.27]
    friction: 0.5
initial:
  posture: standing
  x_m: 0.0
  y_m: 0.0
  yaw_rad: 0.0
