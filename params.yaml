paths:
  raw: data/{regime}/raw
  collect_table: data/{regime}/collect/lifts.csv
  interim: data/{regime}/interim
  processed: data/{regime}/processed
  models: data/{regime}/models
  analytic: data/{regime}/models/analytic
  plans: data/{regime}/plans
  evaluation: data/{regime}/evaluation
  media: data/{regime}/media
  warmstart: data/{regime}/warmstart
  results: results/{regime}
  problems: conf/problem/files
  results_root: results
  regime_map: data/regime_map
robot:
  name: ur5
  control_period_s: 0.008
  tool_frame: suction_tool
  flange_frame: tool0
  effort_limit_nm:
  - 150.0
  - 150.0
  - 150.0
  - 28.0
  - 28.0
  - 28.0
  velocity_limit_rad_s:
  - 3.14159
  - 3.14159
  - 3.14159
  - 3.14159
  - 3.14159
  - 3.14159
  acceleration_limit_rad_s2:
  - 8.0
  - 8.0
  - 8.0
  - 12.0
  - 12.0
  - 12.0
  jerk_limit_rad_s3:
  - 80.0
  - 80.0
  - 80.0
  - 120.0
  - 120.0
  - 120.0
  home_q:
  - 0.0
  - -1.5708
  - 1.5708
  - -1.5708
  - -1.5708
  - 0.0
gripper:
  name: four_cup_30mm
  cup_diameter_m: 0.03
  cup_effective_diameter_m: 0.026
  cup_spacing_m: 0.06
  cup_height_m: 0.012
  plate_offset_m: 0.045
  plate_thickness_m: 0.01
  plate_size_m: 0.09
  vacuum_kpa_gauge: 30.0
  friction_mu: 0.6
  mass_kg: 0.35
object:
  density_kg_m3: 7850.0
  footprint_m:
  - 0.1
  - 0.1
  train_masses_kg:
  - 1.3
  - 1.5
  - 1.7
  - 2.0
  test_masses_kg:
  - 1.3
  - 1.5
  - 1.6
  - 1.7
  all_masses_kg:
  - 1.3
  - 1.5
  - 1.6
  - 1.7
  - 2.0
  - 2.2
  default_mass_kg: 1.5
cells:
  paper:
    timestep_s: 0.001
    gravity_m_s2: 9.81
    p_atm_kpa: 101.325
    control:
      command_period_s: 0.008
      command_delay_periods: 1
      natural_frequency_rad_s: 40.0
      damping_ratio: 1.0
    pneumatics:
      ejector_vacuum_kpa:
        nominal: 30.0
        range:
        - 29.0
        - 31.0
      ejector_flow_nl_min: 9.0
      manifold_volume_cm3: 12.0
      cup_volume_cm3: 1.2
      tube_conductance_nl_min_kpa: 1.0
      discharge_coefficient: 0.6
      air_density_kg_m3: 1.2
      base_leak_mm2:
        nominal: 0.2
        range:
        - 0.19
        - 0.21
      max_leak_mm2: 25.0
    cup:
      friction_mu:
        nominal: 0.6
        range:
        - 0.5
        - 0.7
      static_friction_ratio: 1.5
      restick_time_s: 0.02
      axial_stiffness_n_m:
        nominal: 10000.0
        range:
        - 8500.0
        - 11500.0
      axial_damping_n_s_m: 60.0
      shear_stiffness_n_m:
        nominal: 5000.0
        range:
        - 4250.0
        - 5750.0
      shear_damping_n_s_m: 30.0
      seal_compression_mm: 0.1
      peel_length_mm: 0.2
      shear_peel_ratio: 0.1
      peel_time_constant_s: 0.04
      slip_limit_mm: 0.4
      slip_leak_mm2_per_mm: 0.5
    block:
      placement_offset_mm: 3.0
      yaw_offset_deg: 3.0
    sensor:
      rate_hz: 166.667
      lag_s: 0.004
      noise_kpa:
        nominal: 0.05
        range:
        - 0.03
        - 0.08
      quantum_kpa: 0.01
    outcome:
      separation_mm: 10.0
      settle_s: 0.25
    execute:
      hold_s: 0.5
    lift:
      height_m: 0.3
      v_max_m_s: 1.5
      hold_s: 0.6
      start_xyz_m:
      - 0.6
      - 0.1
      - 0.1
      start_raise_m: 0.1
    calibration:
      history_pull_n: 15.0
  strong:
    timestep_s: 0.001
    gravity_m_s2: 9.81
    p_atm_kpa: 101.325
    control:
      command_period_s: 0.008
      command_delay_periods: 1
      natural_frequency_rad_s: 40.0
      damping_ratio: 1.0
    pneumatics:
      ejector_vacuum_kpa:
        nominal: 40.0
        range:
        - 38.0
        - 42.0
      ejector_flow_nl_min: 9.0
      manifold_volume_cm3: 12.0
      cup_volume_cm3: 1.2
      tube_conductance_nl_min_kpa: 1.0
      discharge_coefficient: 0.6
      air_density_kg_m3: 1.2
      base_leak_mm2:
        nominal: 0.09
        range:
        - 0.075
        - 0.105
      max_leak_mm2: 25.0
    cup:
      friction_mu:
        nominal: 0.6
        range:
        - 0.5
        - 0.7
      static_friction_ratio: 1.0
      restick_time_s: 0.02
      axial_stiffness_n_m:
        nominal: 10000.0
        range:
        - 8500.0
        - 11500.0
      axial_damping_n_s_m: 60.0
      shear_stiffness_n_m:
        nominal: 5000.0
        range:
        - 4250.0
        - 5750.0
      shear_damping_n_s_m: 30.0
      seal_compression_mm: 0.6
      peel_length_mm: 0.2
      shear_peel_ratio: 0.1
      peel_time_constant_s: 0.04
      slip_limit_mm: 0.4
      slip_leak_mm2_per_mm: 0.5
    block:
      placement_offset_mm: 3.0
      yaw_offset_deg: 3.0
    sensor:
      rate_hz: 166.667
      lag_s: 0.004
      noise_kpa:
        nominal: 0.05
        range:
        - 0.03
        - 0.08
      quantum_kpa: 0.01
    outcome:
      separation_mm: 10.0
      settle_s: 0.25
    execute:
      hold_s: 0.5
    lift:
      height_m: 0.3
      v_max_m_s: 1.5
      hold_s: 0.6
      start_xyz_m:
      - 0.6
      - 0.1
      - 0.1
      start_raise_m: 0.1
    calibration:
      history_pull_n: 30.0
collect:
  masses_kg:
  - 1.3
  - 1.5
  - 1.7
  - 2.0
  grasp_angles_deg:
  - 0
  - 30
  - 45
  - 60
  - 90
  a_max_range:
  - 2.0
  - 60.0
  j_max_range:
  - 10.0
  - 4000.0
  n_a: 12
  n_j: 12
  spacing: log
  passes: 4
  max_lifts_per_walk: null
  workers: 2
  seed: 20230601
ingest:
  joint_rate_hz: 125.0
  pressure_rate_hz: 167.0
  raw_roots:
  - data/{regime}/raw
  savgol_window: 5
  savgol_polyorder: 3
  diff_source: qd
  joint_max_gap_s: 0.03
  pressure_max_gap_s: 0.05
  coverage_tol_s: 0.05
label:
  t_step_s: 0.024
  h_values:
  - 1
  - 6
  train_fraction: 0.8
  seed: 20230601
  epsilon: 0.05
  augment_failure: 30
  augment_success: 4
  symmetry: d4
  detector:
    p_atm_kpa: 101.325
    baseline_s: 0.1
    median_samples: 3
    min_vacuum_kpa: 5.0
    lost_fraction: 0.5
    confirm_s: 0.05
    onset_fraction: 0.95
    k_sigma: 8.0
model:
  architectures:
  - 64x64
  - 128x128
  epochs: 60
  patience: 10
  batch_size: 4096
  learning_rate: 0.001
  weight_decay: 0.0
  validation_fraction: 0.15
  threads: 1
  analytic:
    vacuum: logs
    theta_max_deg: 120.0
    n_theta: 121
    a_grid_max_m_s2: 150.0
    a_grid_step_m_s2: 0.05
    azimuths_deg:
    - 0.0
    - 15.0
    - 30.0
    - 45.0
    poly_order: 4
planner:
  t_step_s: 0.024
  d_safe: 0.5
  h: 6
  collision_margin_m: 0.01
  pairs_per_waypoint: 3
  collision_check_period_s: 0.001
  max_motion_time_s: 6.0
  horizon_growth: 1.1
  capacity_block: 4
  reference_start: true
  warm_from_failures: true
  horizon_gallop: true
  scaled_estimate: false
  min_acceleration_estimate: false
  cold_retries: 0
  solver: CLARABEL
  solver_options:
    iterative_refinement_enable: false
    tol_gap_abs: 1.0e-06
    tol_gap_rel: 1.0e-06
  sqp:
    max_iterations: 25
    cold_max_iterations: 8
    trust_initial: 0.3
    trust_min: 0.001
    trust_max: 2.0
    trust_grow: 2.0
    trust_shrink: 0.3
    accept_ratio: 0.1
    grow_ratio: 0.75
    penalty_initial: 100000.0
    penalty_growth: 10.0
    penalty_max: 100000000.0
    constraint_tol: 0.0001
    linear_tol: 1.0e-07
    linearisation_margin: 0.001
    group_margins:
      learned_suction: 0.03
    improvement_tol: 1.0e-05
    projection_trust: 1000.0
    projection_trust_retry: 10.0
    stall_ratio: 0.95
    stall_window: 5
    extrapolate_limit: true
    extrapolate_factor: 2.0
    extrapolate_window: 3
    stop_when_feasible: true
    backtrack_steps:
    - 0.5
    - 0.25
    lazy_trials: true
  uod_toppra:
    clearance_m: 0.05
    clearance_step_m: 0.05
    max_raises: 6
    vertical_points: 0
    check_samples: 240
    gridpoints: 200
    polytope_polar: 12
    polytope_azimuths: 12
    smoothing_step_s: 0.008
    max_smoothing_s: 0.4
    slow_down: 1.03
warmstart:
  data:
    problems: 400
    held_back: 40
    paper_requests: 48
    seed: 20261224
    pick_x_m:
    - 0.35
    - 0.55
    pick_y_m:
    - -0.55
    - -0.35
    place_x_m:
    - 0.35
    - 0.55
    place_y_m:
    - 0.35
    - 0.55
    reverse_fraction: 0.5
    mass_kg:
    - 1.3
    - 1.8
    d_safe:
    - 0.05
    - 0.95
    h_values:
    - 1
    - 6
    max_redraws: 50
  net:
    knots: 16
    hidden_sizes:
    - 128
    - 128
    epochs: 1000
    learning_rate: 0.003
    weight_decay: 1.0e-05
    validation_fraction: 0.15
    horizon_quantile: 0.75
    seed: 7
problem:
  names:
  - transport_0.8m
  - transport_0.9m
  - transport_1.0m
  generate:
    separations_m:
    - 0.8
    - 0.9
    - 1.0
    pick_x_m: 0.45
    table:
      center:
      - 0.35
      - 0.0
      - -0.05
      size:
      - 1.5
      - 2.0
      - 0.1
    obstacle:
      center_xy:
      - 0.65
      - 0.0
      size:
      - 0.6
      - 0.1
      - 0.25
    lift_clearance_m: 0.02
    clearance_margin_m: 0.01
    via_clearance_m: 0.05
media:
  width: 480
  height: 360
  panel_height: 200
  fps: 30
  slow_motion: 2.0
  exaggeration: 5.0
  lead_s: 0.1
  closeup: true
  crf: 28
  trial: 0
  exposures: 8
  still_scale: 2
  max_video_bytes: 5000000
ray:
  address: auto
  max_workers: null
  max_retries: 1
  runtime_env: {}
hardware:
  robot_ip: ''
  controller_hz: 125
  servo:
    speed_rad_s: 0.5
    acceleration_rad_s2: 0.5
    lookahead_s: 0.05
    gain: 500.0
  vacuum:
    digital_output: 0
    steady_window_s: 0.2
    steady_tolerance_kpa: 1.0
    min_vacuum_kpa: 5.0
    timeout_s: 5.0
    release_s: 0.5
  pressure:
    port: /dev/ttyACM0
    baud: 115200
    timeout_s: 0.5
    reconnect_s: 2.0
  payload:
    gripper_mass_kg: 0.6
    gripper_cog_m:
    - 0.0
    - 0.0
    - 0.05
  speed_scaling_tolerance: 0.001
  start_tolerance_rad: 0.01
  move_to_start:
    speed_rad_s: 0.3
    acceleration_rad_s2: 0.5
  limit_tolerance: 0.02
  pre_motion_s: 0.3
  lift:
    lower_a_max: 1.0
    lower_j_max: 10.0
  after_drop: ask
experiment_name: paper
experiment:
  regimes:
  - paper
  - strong
  problems:
  - transport_0.8m
  - transport_0.9m
  - transport_1.0m
  masses_kg:
  - 1.3
  - 1.5
  - 1.6
  - 1.7
  baselines:
  - jgomp
  - gompfit-unimodal
  - gompfit-multimodal
  - uod-toppra
  - uod-toppra-multimodal
  gompst_variants:
  - h: 1
    d_safe: 0.5
  - h: 6
    d_safe: 0.05
  - h: 6
    d_safe: 0.5
  - h: 6
    d_safe: 0.95
  trials: 5
  cell_backend: virtual
  workers: 2
  backend: local
  seed: 20230601
  grid:
    h: 6
    d_safe:
    - 0.05
    - 0.15
    - 0.25
    - 0.35
    - 0.45
    - 0.55
    - 0.65
    - 0.75
    - 0.85
    - 0.95
    masses_kg:
    - 1.2
    - 1.3
    - 1.4
    - 1.5
    - 1.6
    - 1.7
    - 1.8
    - 1.9
    - 2.0
    - 2.1
    - 2.2
    problems:
    - transport_0.9m
  cell_targets:
    trials: 5
    seed: 7
    hold_s: 10.0
    hold_masses_kg:
    - 1.3
    - 1.5
    - 1.7
    - 2.0
    randomised_cells: 8
    slow_ratios:
      1.3: 1.7
      1.5: 2.09
      1.6: 2.09
      1.7: 3.29
    drop_at_least: 0.8
    hold_at_least: 0.9
  regime_map:
    from: paper
    to: strong
    levels: 5
    overrides:
      collect:
        passes: 1
        grasp_angles_deg:
        - 0
        - 45
        - 90
      label:
        h_values:
        - 6
      model:
        architectures:
        - 64x64
      experiment:
        masses_kg:
        - 1.3
        - 1.5
        - 1.7
        baselines:
        - jgomp
        - gompfit-multimodal
        gompst_variants:
        - h: 6
          d_safe: 0.05
        - h: 6
          d_safe: 0.5
        trials: 3
  example:
    problem: transport_0.8m
    mass_kg: 1.5
seed: 20230601
