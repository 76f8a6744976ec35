# The paper's pre-motion library (section III-E and V): about 1000 tasks (918) over the motions
# of the experiments: the four jumps over a grid of distances (the front jump also onto and off
# platforms), yaw spins over angles, the four flips over distances, front jumps and side flips
# over ground boxes of 5 to 35 cm (the paper's range). Format: docs/library-format.md.
# Build: jump-library build --spec library/paper.yaml --out out/library-paper
# (resumable: run it again to continue an interrupted build).
robot: mini-cheetah-paper
base_seed: 1
seeds_per_task: 3
families:
  # Front jumps, 5 to 80 cm in 1 cm steps: 76 tasks.
  - motion: front-jump
    dx_m: {from: 0.05, to: 0.80, step: 0.01}
  # Front jumps onto 5-15 cm platforms and 5-10 cm down, 45 to 80 cm in 5 mm steps: 71 x 5 = 355.
  # Not shorter: the platform edge (half way) must lie beyond the front feet (0.19 m ahead of the
  # CoM), otherwise the feet would start above the other floor.
  - motion: front-jump
    dx_m: {from: 0.45, to: 0.80, step: 0.005}
    dz_m: [-0.10, -0.05, 0.05, 0.10, 0.15]
  # Rear jumps, 5 to 60 cm: 56.
  - motion: rear-jump
    dx_m: {from: -0.60, to: -0.05, step: 0.01}
  # Sideways jumps, 5 to 50 cm: 46 each.
  - motion: left-jump
    dy_m: {from: 0.05, to: 0.50, step: 0.01}
  - motion: right-jump
    dy_m: {from: -0.50, to: -0.05, step: 0.01}
  # Yaw spins in place, every 5 deg of either sense: 72 (the paper splits the spin by angle only).
  - motion: yaw-spin
    rotation_deg: {from: 5, to: 180, step: 5}
  - motion: yaw-spin
    rotation_deg: {from: -180, to: -5, step: 5}
  # The four flips (a full turn), 0 to 50 cm of travel: 51 each.
  - motion: front-flip
    dx_m: {from: 0.0, to: 0.50, step: 0.01}
  - motion: back-flip
    dx_m: {from: -0.50, to: 0.0, step: 0.01}
  - motion: left-flip
    dy_m: {from: 0.0, to: 0.50, step: 0.01}
  - motion: right-flip
    dy_m: {from: -0.50, to: 0.0, step: 0.01}
  # Front jumps over a 2 cm wide box 5-35 cm high, half way: 3 x 7 = 21.
  - motion: front-jump
    dx_m: [0.60, 0.65, 0.70]
    ground_obstacles:
      - [{start_m: 0.28, end_m: 0.30, height_m: 0.05}]
      - [{start_m: 0.28, end_m: 0.30, height_m: 0.10}]
      - [{start_m: 0.28, end_m: 0.30, height_m: 0.15}]
      - [{start_m: 0.28, end_m: 0.30, height_m: 0.20}]
      - [{start_m: 0.28, end_m: 0.30, height_m: 0.25}]
      - [{start_m: 0.28, end_m: 0.30, height_m: 0.30}]
      - [{start_m: 0.28, end_m: 0.30, height_m: 0.35}]
  # Side flips over a 2 cm wide box 5-35 cm high, half way: 2 x 3 x 7 = 42. The box with its
  # margins must lie between the start feet (0.125 m to the side of the CoM) and the landing feet
  # (dy - 0.125 m) with room to lift them, hence dy >= 0.4 m.
  - motion: left-flip
    dy_m: 0.40
    ground_obstacles:
      - [{start_m: 0.190, end_m: 0.210, height_m: 0.05}]
      - [{start_m: 0.190, end_m: 0.210, height_m: 0.10}]
      - [{start_m: 0.190, end_m: 0.210, height_m: 0.15}]
      - [{start_m: 0.190, end_m: 0.210, height_m: 0.20}]
      - [{start_m: 0.190, end_m: 0.210, height_m: 0.25}]
      - [{start_m: 0.190, end_m: 0.210, height_m: 0.30}]
      - [{start_m: 0.190, end_m: 0.210, height_m: 0.35}]
  - motion: left-flip
    dy_m: 0.45
    ground_obstacles:
      - [{start_m: 0.215, end_m: 0.235, height_m: 0.05}]
      - [{start_m: 0.215, end_m: 0.235, height_m: 0.10}]
      - [{start_m: 0.215, end_m: 0.235, height_m: 0.15}]
      - [{start_m: 0.215, end_m: 0.235, height_m: 0.20}]
      - [{start_m: 0.215, end_m: 0.235, height_m: 0.25}]
      - [{start_m: 0.215, end_m: 0.235, height_m: 0.30}]
      - [{start_m: 0.215, end_m: 0.235, height_m: 0.35}]
  - motion: left-flip
    dy_m: 0.50
    ground_obstacles:
      - [{start_m: 0.240, end_m: 0.260, height_m: 0.05}]
      - [{start_m: 0.240, end_m: 0.260, height_m: 0.10}]
      - [{start_m: 0.240, end_m: 0.260, height_m: 0.15}]
      - [{start_m: 0.240, end_m: 0.260, height_m: 0.20}]
      - [{start_m: 0.240, end_m: 0.260, height_m: 0.25}]
      - [{start_m: 0.240, end_m: 0.260, height_m: 0.30}]
      - [{start_m: 0.240, end_m: 0.260, height_m: 0.35}]
  - motion: right-flip
    dy_m: -0.40
    ground_obstacles:
      - [{start_m: -0.210, end_m: -0.190, height_m: 0.05}]
      - [{start_m: -0.210, end_m: -0.190, height_m: 0.10}]
      - [{start_m: -0.210, end_m: -0.190, height_m: 0.15}]
      - [{start_m: -0.210, end_m: -0.190, height_m: 0.20}]
      - [{start_m: -0.210, end_m: -0.190, height_m: 0.25}]
      - [{start_m: -0.210, end_m: -0.190, height_m: 0.30}]
      - [{start_m: -0.210, end_m: -0.190, height_m: 0.35}]
  - motion: right-flip
    dy_m: -0.45
    ground_obstacles:
      - [{start_m: -0.235, end_m: -0.215, height_m: 0.05}]
      - [{start_m: -0.235, end_m: -0.215, height_m: 0.10}]
      - [{start_m: -0.235, end_m: -0.215, height_m: 0.15}]
      - [{start_m: -0.235, end_m: -0.215, height_m: 0.20}]
      - [{start_m: -0.235, end_m: -0.215, height_m: 0.25}]
      - [{start_m: -0.235, end_m: -0.215, height_m: 0.30}]
      - [{start_m: -0.235, end_m: -0.215, height_m: 0.35}]
  - motion: right-flip
    dy_m: -0.50
    ground_obstacles:
      - [{start_m: -0.260, end_m: -0.240, height_m: 0.05}]
      - [{start_m: -0.260, end_m: -0.240, height_m: 0.10}]
      - [{start_m: -0.260, end_m: -0.240, height_m: 0.15}]
      - [{start_m: -0.260, end_m: -0.240, height_m: 0.20}]
      - [{start_m: -0.260, end_m: -0.240, height_m: 0.25}]
      - [{start_m: -0.260, end_m: -0.240, height_m: 0.30}]
      - [{start_m: -0.260, end_m: -0.240, height_m: 0.35}]
