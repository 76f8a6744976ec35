# A small pre-motion library (20 tasks) for the demo and the tests: a few distances of each jump,
# three spins, the four flips at their defaults and a left flip over boxes. Format: docs/library-format.md.
# Build: jump-library build --spec library/quick.yaml --out out/library-quick
robot: mini-cheetah-paper
base_seed: 1
seeds_per_task: 2
families:
  - motion: front-jump
    dx_m: {from: 0.2, to: 0.4, step: 0.1}
  - motion: rear-jump
    dx_m: [-0.2, -0.3]
  - motion: left-jump
    dy_m: [0.2, 0.3]
  - motion: right-jump
    dy_m: [-0.2, -0.3]
  - motion: yaw-spin
    rotation_deg: [90, 180, -90]
  - motion: front-flip
    dx_m: [0.2, 0.3]
  - motion: back-flip
    dx_m: [-0.2]
  - motion: left-flip
    dy_m: [0.2]
  - motion: right-flip
    dy_m: [-0.2]
  # A side flip over a 2 cm box of 5, 10 and 15 cm half way (paper.yaml found these on seed 2).
  - motion: left-flip
    dy_m: 0.4
    ground_obstacles:
      - [{start_m: 0.19, end_m: 0.21, height_m: 0.05}]
      - [{start_m: 0.19, end_m: 0.21, height_m: 0.10}]
      - [{start_m: 0.19, end_m: 0.21, height_m: 0.15}]
