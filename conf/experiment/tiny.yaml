# @package _global_
# A few-minute version of the whole chain, run end to end in CI.
experiment_name: tiny

# One problem, one mass, the headline GOMP-ST (planner.h, planner.d_safe) against the baselines,
# a 2 x 2 suction grid and 2 trials per trajectory. Other groups add their tiny keys below.
experiment:
  regimes: [paper, strong]
  problems: [transport_0.8m]
  masses_kg: [1.5]
  baselines: [jgomp, gompfit-unimodal, gompfit-multimodal, uod-toppra, uod-toppra-multimodal]
  gompst_variants: []
  trials: 2
  # Robot of collect/evaluate: `virtual` (the MuJoCo cell) or `ur` (a real UR arm through ur_rtde,
  # conf/hardware/ur.yaml, docs/hardware.md; one arm: workers must be 1). Not experiment.backend,
  # which chooses where the work runs.
  cell_backend: virtual
  workers: 2
  backend: local
  seed: ${seed}
  grid:
    h: 6
    d_safe: [0.05, 0.95]
    masses_kg: [1.3, 1.7]
    problems: [transport_0.8m]
  cell_targets:
    trials: 1
    seed: 7
    hold_s: 1.0
    hold_masses_kg: [2.0]
    randomised_cells: 2
    slow_ratios: {1.7: 3.29}
    drop_at_least: 0.8
    hold_at_least: 0.9
  regime_map:
    from: paper
    to: strong
    levels: 2
    overrides:
      label: {h_values: [6]}
      experiment: {baselines: [jgomp], gompst_variants: [], trials: 1}
  example:
    problem: transport_0.8m
    mass_kg: 1.5

# The tiny learned model (a few dozen lifts) is often too poor for GOMP-ST to find any feasible
# motion; a shorter horizon cap keeps such an infeasible search (and CI) short.
planner:
  max_motion_time_s: 2.5

# The warm start at CI scale: a handful of plans, a short training.
warmstart:
  data:
    problems: 10
    held_back: 3
    paper_requests: 2
    h_values: [6]
  net:
    knots: 8
    hidden_sizes: [32, 32]
    epochs: 300

# Suction models (engineer D): one architecture per h, a short training, a coarser analytic grid.
model:
  architectures: ["64x64"]
  epochs: 8
  patience: 3
  analytic:
    a_grid_step_m_s2: 0.1

# Data collection at CI scale: 2 masses x 2 angles on a 6 x 6 grid, one pass (~40 lifts).
collect:
  masses_kg: [1.3, 2.0]
  grasp_angles_deg: [0, 90]
  n_a: 6
  n_j: 6
  passes: 1

# Media at CI scale: small panels, few frames (the stage must stay a few seconds).
media:
  width: 160
  height: 120
  panel_height: 96
  fps: 10
  slow_motion: 1.0
  closeup: false
  exposures: 4
  still_scale: 1
