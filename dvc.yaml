# The pipeline. Each stage is a thin entry point under stages/ over library code; it lists its own
# code and only the param keys it reads. Paths come from params.yaml (`paths` group).
stages:
  # --- the virtual test cell: calibration evidence (results/cell/README.md) --------------------
  cell_calibration:
    cmd: python stages/cell_calibration.py
    deps:
      - stages/cell_calibration.py
      - src/gompst/cell
      - src/gompst/robot/model.py
      - src/gompst/robot/ik.py
      - src/gompst/data/rawlog.py
    params:
      - cell
      - robot
      - gripper
      - object.all_masses_kg
      - object.footprint_m
      - object.density_kg_m3
      - paths.results
    plots:
      - ${paths.results}/cell/lifts.png:
          cache: false
      - ${paths.results}/cell/boundary.png:
          cache: false
      - ${paths.results}/cell/pressure_lead.png:
          cache: false
      - ${paths.results}/cell/history.png:
          cache: false
      - ${paths.results}/cell/seeds.png:
          cache: false
    metrics:
      - ${paths.results}/cell/calibration.json:
          cache: false
  # Does the pressure rule of `label` find the cell's true separation (issue 4's 12 ms check)?
  cell_label_check:
    cmd: python stages/cell_label_check.py
    deps:
      - stages/cell_label_check.py
      - src/gompst/cell
      - src/gompst/robot/model.py
      - src/gompst/robot/ik.py
      - src/gompst/robot/specific_force.py
      - src/gompst/data/rawlog.py
      - src/gompst/data/ingest.py
      - src/gompst/data/label.py
    params:
      - cell
      - robot
      - gripper
      - ingest
      - label
      - object.footprint_m
      - object.density_kg_m3
      - paths.results
    metrics:
      - ${paths.results}/cell/label_agreement.json:
          cache: false
  # --- self-supervised data: collect -> ingest -> label (docs/raw-log-format.md) ---------------
  collect:
    cmd: python stages/collect.py
    deps:
      - stages/collect.py
      - src/gompst/data/collect.py
      - src/gompst/data/rawlog.py
      - src/gompst/data/label.py
      - src/gompst/cell
      - src/gompst/robot
    params:
      - collect
      - cell
      - robot
      - gripper
      - object.footprint_m
      - object.density_kg_m3
      - label.detector
      - paths.raw
      - paths.collect_table
      - paths.results
    outs:
      - ${paths.raw}
      - ${paths.collect_table}
      - ${paths.results}/data/collect_grid.csv:
          cache: false
      - ${paths.results}/data/collect_grid.png:
          cache: false
    metrics:
      - ${paths.results}/data/collect_summary.json:
          cache: false
  ingest:
    cmd: python stages/ingest.py
    deps:
      - stages/ingest.py
      - src/gompst/data/ingest.py
      - src/gompst/data/rawlog.py
      - src/gompst/robot/specific_force.py
      - src/gompst/robot/model.py
      - ${paths.raw}
    params:
      - ingest
      - robot
      - gripper
      - paths.raw
      - paths.interim
      - paths.results
    outs:
      - ${paths.interim}
    metrics:
      - ${paths.results}/data/ingest_summary.json:
          cache: false
  label:
    cmd: python stages/label.py
    deps:
      - stages/label.py
      - src/gompst/data/label.py
      - src/gompst/data/augment.py
      - src/gompst/data/ingest.py
      - ${paths.interim}
    params:
      - label
      - ingest.pressure_rate_hz
      - ingest.joint_rate_hz
      - paths.interim
      - paths.processed
      - paths.results
    outs:
      - ${paths.processed}
    metrics:
      - ${paths.results}/data/label_summary.json:
          cache: false
  # --- suction models: learned g_theta sweep (h x architecture), selection, analytic, compare ---
  train:
    matrix:
      h: ${label.h_values}
      arch: ${model.architectures}
    cmd: python stages/train.py train --h ${item.h} --arch ${item.arch}
    deps:
      - stages/train.py
      - src/gompst/learn/mlp.py
      - src/gompst/learn/train.py
      - src/gompst/learn/modelfile.py
      - src/gompst/learn/metrics.py
      - ${paths.processed}/h${item.h}/train.parquet
      - ${paths.processed}/h${item.h}/test.parquet
    params:
      - seed
      - label.t_step_s
      - model.epochs
      - model.patience
      - model.batch_size
      - model.learning_rate
      - model.weight_decay
      - model.validation_fraction
      - model.threads
      - paths.processed
      - paths.models
      - paths.results
    outs:
      - ${paths.models}/sweep/h${item.h}/${item.arch}
    metrics:
      - ${paths.results}/models/sweep/h${item.h}/${item.arch}/metrics.json:
          cache: false
    plots:
      - ${paths.results}/models/sweep/h${item.h}/${item.arch}/training_curve.csv:
          cache: false
          x: epoch
          y: val_loss
      - ${paths.results}/models/sweep/h${item.h}/${item.arch}/reliability.csv:
          cache: false
          x: mean_predicted
          y: observed_rate
  select_model:
    foreach: ${label.h_values}
    do:
      cmd: python stages/train.py select --h ${item}
      deps:
        - stages/train.py
        - src/gompst/learn/modelfile.py
        - ${paths.models}/sweep/h${item}
      params:
        - label.t_step_s
        - model.architectures
        - paths.models
        - paths.results
      outs:
        - ${paths.models}/h${item}/model.pt
        - ${paths.models}/h${item}/model.json
      metrics:
        - ${paths.results}/models/h${item}_selected.json:
            cache: false
  analytic:
    cmd: python stages/analytic.py
    deps:
      - stages/analytic.py
      - src/gompst/constraints/multimodal_model.py
      - src/gompst/constraints/analytic.py
      - src/gompst/robot/model.py
    params:
      - gripper
      - object.footprint_m
      - object.density_kg_m3
      - object.all_masses_kg
      - object.default_mass_kg
      - model.analytic
      - paths.analytic
      - paths.results
    outs:
      - ${paths.analytic}/analytic.json
      - ${paths.results}/models/analytic.json:
          cache: false
      - ${paths.results}/models/a_v_theta.png:
          cache: false
  compare_models:
    cmd: python stages/compare_models.py
    deps:
      - stages/compare_models.py
      - src/gompst/constraints/analytic.py
      - src/gompst/constraints/multimodal_model.py
      - src/gompst/learn
      - ${paths.processed}/h1/test.parquet
      - ${paths.processed}/h6/test.parquet
      - ${paths.models}/h1/model.pt
      - ${paths.models}/h6/model.pt
      - ${paths.analytic}/analytic.json
    params:
      - label.h_values
      - label.t_step_s
      - gripper
      - object
      - model.analytic
      - paths.processed
      - paths.models
      - paths.analytic
      - paths.results
    outs:
      - ${paths.results}/models/comparison.csv:
          cache: false
      - ${paths.results}/models/comparison_by_mass.csv:
          cache: false
      - ${paths.results}/models/comparison.md:
          cache: false
      - ${paths.results}/models/comparison.png:
          cache: false
      - ${paths.results}/models/reliability.png:
          cache: false
    metrics:
      - ${paths.results}/models/comparison.json:
          cache: false
  # --- problems: draw the paper's transport problems (files generated by make_problems) -------
  problems:
    cmd: python stages/problems.py
    deps:
      - stages/problems.py
      - src/gompst/experiments/problems.py
      - src/gompst/robot/model.py
      - src/gompst/robot/collision.py
      - ${paths.problems}
    params:
      - problem.names
      - paths.problems
      - paths.results
      - robot
      - gripper
    outs:
      - ${paths.results}/problems/problems.png:
          cache: false
  # --- experiment (Table 1 + suction grid in the virtual cell): plan -> evaluate -> report ------
  plan:
    cmd: python stages/plan.py --kind table
    deps:
      - stages/plan.py
      - src/gompst/experiments/cases.py
      - src/gompst/experiments/planning.py
      - src/gompst/experiments/batch.py
      - src/gompst/experiments/problems.py
      - src/gompst/planner
      - src/gompst/constraints
      - src/gompst/robot
      - src/gompst/learn
      - ${paths.problems}
      - ${paths.models}
    params:
      - experiment.problems
      - experiment.masses_kg
      - experiment.baselines
      - experiment.gompst_variants
      - experiment.workers
      - planner
      - robot
      - gripper
      - object
      - paths.problems
      - paths.models
      - paths.analytic
      - paths.plans
    outs:
      - ${paths.plans}/table
      - ${paths.plans}/table.csv
      - ${paths.plans}/table_summary.json
  plan_grid:
    cmd: python stages/plan.py --kind grid
    deps:
      - stages/plan.py
      - src/gompst/experiments/cases.py
      - src/gompst/experiments/planning.py
      - src/gompst/experiments/batch.py
      - src/gompst/experiments/problems.py
      - src/gompst/planner
      - src/gompst/constraints
      - src/gompst/robot
      - src/gompst/learn
      - ${paths.problems}
      - ${paths.models}
    params:
      # Not planner.h / planner.d_safe: the grid fixes its own (h, d_safe) values, so a headline
      # ablation (`dvc exp run -S planner.d_safe=...`) does not re-plan the grid.
      - experiment.grid
      - experiment.workers
      - planner.t_step_s
      - planner.collision_margin_m
      - planner.pairs_per_waypoint
      - planner.max_motion_time_s
      - planner.horizon_growth
      - planner.capacity_block
      - planner.reference_start
      - planner.warm_from_failures
      - planner.horizon_gallop
      - planner.scaled_estimate
      - planner.cold_retries
      - planner.solver
      - planner.solver_options
      - planner.sqp
      - robot
      - gripper
      - object
      - paths.problems
      - paths.models
      - paths.plans
    outs:
      - ${paths.plans}/grid
      - ${paths.plans}/grid.csv
      - ${paths.plans}/grid_summary.json
  evaluate:
    cmd: python stages/evaluate.py
    deps:
      - stages/evaluate.py
      - src/gompst/experiments/cases.py
      - src/gompst/experiments/evaluate.py
      - src/gompst/experiments/batch.py
      - src/gompst/experiments/problems.py
      - src/gompst/cell
      - ${paths.problems}
      - ${paths.plans}/table
      - ${paths.plans}/table.csv
    params:
      - experiment.problems
      - experiment.masses_kg
      - experiment.baselines
      - experiment.gompst_variants
      - experiment.trials
      - experiment.workers
      - experiment.seed
      - planner.h
      - planner.d_safe
      - cell
      - robot
      - gripper
      - object
      - paths.problems
      - paths.plans
      - paths.evaluation
    outs:
      - ${paths.evaluation}/trials.csv
      - ${paths.evaluation}/summary.json
  report:
    cmd: python stages/report.py
    deps:
      - stages/report.py
      - src/gompst/experiments/cases.py
      - src/gompst/experiments/report.py
      - src/gompst/experiments/figures.py
      - ${paths.plans}/table
      - ${paths.plans}/table.csv
      - ${paths.plans}/grid.csv
      - ${paths.evaluation}/trials.csv
      - ${paths.models}
    params:
      - experiment_name
      - experiment.problems
      - experiment.masses_kg
      - experiment.baselines
      - experiment.gompst_variants
      - experiment.example
      - planner.h
      - planner.d_safe
      - planner.t_step_s
      - object.train_masses_kg
      - robot
      - gripper
      - paths.models
      - paths.plans
      - paths.evaluation
      - paths.results
    outs:
      - ${paths.results}/table1.md:
          cache: false
      - ${paths.results}/table1.tex:
          cache: false
      - ${paths.results}/table1.csv:
          cache: false
      - ${paths.results}/suction_grid.csv:
          cache: false
      - ${paths.results}/suction_grid.png:
          cache: false
      - ${paths.results}/success_vs_time.png:
          cache: false
      - ${paths.results}/example_boundary.png:
          cache: false
    metrics:
      - ${paths.results}/metrics.json:
          cache: false
