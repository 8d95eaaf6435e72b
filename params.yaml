paths:
  raw: data/raw
  collect_table: data/collect/lifts.csv
  interim: data/interim
  processed: data/processed
  models: data/models
  analytic: data/models/analytic
  plans: data/plans
  evaluation: data/evaluation
  problems: conf/problem/files
  results: results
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
cell:
  timestep_s: 0.0005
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
  workers: 2
ingest:
  schema_version: 1
  joint_rate_hz: 125.0
  pressure_rate_hz: 167.0
label:
  t_step_s: 0.024
  h_values:
  - 1
  - 6
  train_fraction: 0.8
  epsilon: 0.05
  augment_failure: 30
  augment_success: 4
model:
  hidden_sizes:
  - - 64
    - 64
  - - 128
    - 128
  epochs: 30
  batch_size: 4096
  learning_rate: 0.001
  weight_decay: 0.0
planner:
  t_step_s: 0.024
  d_safe: 0.5
  h: 6
  collision_margin_m: 0.01
problem:
  names:
  - transport_0.8m
  - transport_0.9m
  - transport_1.0m
experiment_name: paper
seed: 20230601
