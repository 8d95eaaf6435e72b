# The pipeline. Each stage is a thin entry point under stages/ over library code; it lists its own
# code and only the param keys it reads. Paths come from params.yaml (`paths` group): a regime's
# folders are data/<regime>/... and results/<regime>/... (conf/paths, "{regime}"), spelled here
# with ${item}. Every stage from cell_calibration to report runs once per regime of
# experiment.regimes (foreach / matrix); `problems` and `regime_map` are shared.
stages:
  # --- the virtual test cell: calibration evidence (results/cell/README.md) --------------------
  cell_calibration:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/cell_calibration.py --regime ${item}
      deps:
        - stages/cell_calibration.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/io.py
        - src/gompst/cell
        - src/gompst/robot/model.py
        - src/gompst/robot/ik.py
        - src/gompst/data/rawlog.py
      params:
        - cells.${item}
        - robot
        - gripper
        - object.all_masses_kg
        - object.footprint_m
        - object.density_kg_m3
        - paths.results
      plots:
        - results/${item}/cell/lifts.png:
            cache: false
        - results/${item}/cell/boundary.png:
            cache: false
        - results/${item}/cell/pressure_lead.png:
            cache: false
        - results/${item}/cell/history.png:
            cache: false
        - results/${item}/cell/seeds.png:
            cache: false
      metrics:
        - results/${item}/cell/calibration.json:
            cache: false
  # Calibration targets R1-R3 (the paper's baselines: J-GOMP drops, slowed J-GOMP holds, static holds)
  cell_targets:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/cell_targets.py --regime ${item}
      deps:
        - stages/cell_targets.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/constraints/analytic.py
        - src/gompst/constraints/base.py
        - src/gompst/constraints/collision.py
        - src/gompst/constraints/learned.py
        - src/gompst/constraints/multimodal_model.py
        - src/gompst/constraints/suction.py
        - src/gompst/constraints/suction_polytope.py
        - src/gompst/data/rawlog.py
        - src/gompst/io.py
        - src/gompst/learn/mlp.py
        - src/gompst/learn/modelfile.py
        - src/gompst/learn/warmstart.py
        - src/gompst/experiments/cell_targets.py
        - src/gompst/experiments/batch.py
        - src/gompst/parallel
        - src/gompst/problem.py
        - src/gompst/cell
        - src/gompst/planner
        - src/gompst/robot
        - ${paths.problems}
      params:
        - cells.${item}
        - experiment.cell_targets
        - experiment.problems
        - experiment.workers
        - planner
        - robot
        - gripper
        - object
        - paths.problems
        - paths.results
      outs:
        - results/${item}/cell/targets.md:
            cache: false
      metrics:
        - results/${item}/cell/targets.json:
            cache: false
  # Does the pressure rule of `label` find the cell's true separation (issue 4's 12 ms check)?
  cell_label_check:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/cell_label_check.py --regime ${item}
      deps:
        - stages/cell_label_check.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/data/augment.py
        - src/gompst/io.py
        - src/gompst/cell
        - src/gompst/robot/model.py
        - src/gompst/robot/ik.py
        - src/gompst/robot/specific_force.py
        - src/gompst/data/rawlog.py
        - src/gompst/data/ingest.py
        - src/gompst/data/label.py
      params:
        - cells.${item}
        - robot
        - gripper
        - ingest
        - label
        - object.footprint_m
        - object.density_kg_m3
        - paths.results
      metrics:
        - results/${item}/cell/label_agreement.json:
            cache: false
  # --- self-supervised data: collect -> ingest -> label (docs/raw-log-format.md) ---------------
  collect:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/collect.py --regime ${item}
      deps:
        - src/gompst/hardware
        - stages/collect.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/data/augment.py
        - src/gompst/data/ingest.py
        - src/gompst/io.py
        - src/gompst/data/collect.py
        - src/gompst/parallel
        - src/gompst/data/rawlog.py
        - src/gompst/data/label.py
        - src/gompst/cell
        - src/gompst/robot
      params:
        - experiment.cell_backend
        - hardware
        - collect
        - cells.${item}
        - robot
        - gripper
        - object.footprint_m
        - object.density_kg_m3
        - label.detector
        - paths.raw
        - paths.collect_table
        - paths.results
      outs:
        - data/${item}/raw
        - data/${item}/collect/lifts.csv
        - results/${item}/data/collect_grid.csv:
            cache: false
        - results/${item}/data/collect_grid.png:
            cache: false
      metrics:
        - results/${item}/data/collect_summary.json:
            cache: false
  ingest:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/ingest.py --regime ${item}
      deps:
        - stages/ingest.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/io.py
        - src/gompst/data/ingest.py
        - src/gompst/data/rawlog.py
        - src/gompst/robot/specific_force.py
        - src/gompst/robot/model.py
        - data/${item}/raw
      params:
        - ingest
        - robot
        - gripper
        - paths.raw
        - paths.interim
        - paths.results
      outs:
        - data/${item}/interim
      metrics:
        - results/${item}/data/ingest_summary.json:
            cache: false
  label:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/label.py --regime ${item}
      deps:
        - stages/label.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/data/rawlog.py
        - src/gompst/io.py
        - src/gompst/robot/model.py
        - src/gompst/robot/specific_force.py
        - src/gompst/data/label.py
        - src/gompst/data/augment.py
        - src/gompst/data/ingest.py
        - data/${item}/interim
      params:
        - label
        - ingest.pressure_rate_hz
        - ingest.joint_rate_hz
        - paths.interim
        - paths.processed
        - paths.results
      outs:
        - data/${item}/processed
      metrics:
        - results/${item}/data/label_summary.json:
            cache: false
  # --- suction models: learned g_theta sweep (h x architecture), selection, analytic, compare ---
  train:
    matrix:
      regime: ${experiment.regimes}
      h: ${label.h_values}
      arch: ${model.architectures}
    cmd: python stages/train.py --regime ${item.regime} train --h ${item.h} --arch ${item.arch}
    deps:
      - stages/train.py
      - src/gompst/config.py
      - src/gompst/kernels.py
      - src/gompst/pinned_kernels.py
      - src/gompst/inputfiles.py
      - src/gompst/io.py
      - src/gompst/learn/mlp.py
      - src/gompst/learn/train.py
      - src/gompst/learn/modelfile.py
      - src/gompst/learn/metrics.py
      - data/${item.regime}/processed/h${item.h}/train.parquet
      - data/${item.regime}/processed/h${item.h}/test.parquet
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
      - data/${item.regime}/models/sweep/h${item.h}/${item.arch}
    metrics:
      - results/${item.regime}/models/sweep/h${item.h}/${item.arch}/metrics.json:
          cache: false
    plots:
      - results/${item.regime}/models/sweep/h${item.h}/${item.arch}/training_curve.csv:
          cache: false
          x: epoch
          y: val_loss
      - results/${item.regime}/models/sweep/h${item.h}/${item.arch}/reliability.csv:
          cache: false
          x: mean_predicted
          y: observed_rate
  select_model:
    matrix:
      regime: ${experiment.regimes}
      h: ${label.h_values}
    cmd: python stages/train.py --regime ${item.regime} select --h ${item.h}
    deps:
      - stages/train.py
      - src/gompst/config.py
      - src/gompst/kernels.py
      - src/gompst/pinned_kernels.py
      - src/gompst/inputfiles.py
      - src/gompst/io.py
      - src/gompst/learn/metrics.py
      - src/gompst/learn/mlp.py
      - src/gompst/learn/train.py
      - src/gompst/learn/modelfile.py
      - data/${item.regime}/models/sweep/h${item.h}
    params:
      - label.t_step_s
      - model.architectures
      - paths.models
      - paths.results
    outs:
      - data/${item.regime}/models/h${item.h}/model.pt
      - data/${item.regime}/models/h${item.h}/model.json
    metrics:
      - results/${item.regime}/models/h${item.h}_selected.json:
          cache: false
  analytic:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/analytic.py --regime ${item}
      deps:
        - stages/analytic.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/constraints/base.py
        - src/gompst/constraints/suction.py
        - src/gompst/data/augment.py
        - src/gompst/data/ingest.py
        - src/gompst/data/rawlog.py
        - src/gompst/io.py
        - src/gompst/robot/specific_force.py
        - src/gompst/constraints/multimodal_model.py
        - src/gompst/constraints/analytic.py
        - src/gompst/robot/model.py
        - src/gompst/data/label.py
        - data/${item}/processed/lifts.csv
      params:
        - paths.processed
        - gripper
        - object.footprint_m
        - object.density_kg_m3
        - object.all_masses_kg
        - object.default_mass_kg
        - model.analytic
        - paths.analytic
        - paths.results
      outs:
        - data/${item}/models/analytic/analytic.json
        - results/${item}/models/analytic.json:
            cache: false
        - results/${item}/models/a_v_theta.png:
            cache: false
  compare_models:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/compare_models.py --regime ${item}
      deps:
        - stages/compare_models.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/constraints/base.py
        - src/gompst/constraints/suction.py
        - src/gompst/io.py
        - src/gompst/robot/model.py
        - src/gompst/robot/specific_force.py
        - src/gompst/constraints/analytic.py
        - src/gompst/constraints/multimodal_model.py
        - src/gompst/learn
        - data/${item}/processed/h1/test.parquet
        - data/${item}/processed/h6/test.parquet
        - data/${item}/models/h1/model.pt
        - data/${item}/models/h6/model.pt
        - data/${item}/models/analytic/analytic.json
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
        - results/${item}/models/comparison.csv:
            cache: false
        - results/${item}/models/comparison_by_mass.csv:
            cache: false
        - results/${item}/models/comparison.md:
            cache: false
        - results/${item}/models/comparison.png:
            cache: false
        - results/${item}/models/reliability.png:
            cache: false
      metrics:
        - results/${item}/models/comparison.json:
            cache: false
  # --- problems: draw the paper's transport problems (files generated by make_problems) -------
  problems:
    cmd: python stages/problems.py
    deps:
      - stages/problems.py
      - src/gompst/config.py
      - src/gompst/kernels.py
      - src/gompst/pinned_kernels.py
      - src/gompst/inputfiles.py
      - src/gompst/io.py
      - src/gompst/robot/ik.py
      - src/gompst/problem.py
      - src/gompst/robot/model.py
      - src/gompst/robot/collision.py
      - ${paths.problems}
    params:
      - problem.names
      - paths.problems
      - paths.results_root
      - robot
      - gripper
    outs:
      - ${paths.results_root}/problems/problems.png:
          cache: false
  # --- experiment (Table 1 + suction grid in the virtual cell): plan -> evaluate -> report ------
  plan:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/plan.py --regime ${item} --kind table
      deps:
        - stages/plan.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/io.py
        - src/gompst/experiments/cases.py
        - src/gompst/experiments/planning.py
        - src/gompst/experiments/batch.py
        - src/gompst/parallel
        - src/gompst/problem.py
        - src/gompst/planner
        - src/gompst/constraints
        - src/gompst/robot
        - src/gompst/learn
        - ${paths.problems}
        - data/${item}/models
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
        - data/${item}/plans/table
        - data/${item}/plans/table.csv
        - data/${item}/plans/table_summary.json
  plan_grid:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/plan.py --regime ${item} --kind grid
      deps:
        - stages/plan.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/io.py
        - src/gompst/experiments/cases.py
        - src/gompst/experiments/planning.py
        - src/gompst/experiments/batch.py
        - src/gompst/parallel
        - src/gompst/problem.py
        - src/gompst/planner
        - src/gompst/constraints
        - src/gompst/robot
        - src/gompst/learn
        - ${paths.problems}
        - data/${item}/models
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
        - data/${item}/plans/grid
        - data/${item}/plans/grid.csv
        - data/${item}/plans/grid_summary.json
  evaluate:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/evaluate.py --regime ${item}
      deps:
        - src/gompst/hardware
        - src/gompst/data/augment.py
        - src/gompst/data/collect.py
        - src/gompst/data/ingest.py
        - src/gompst/data/label.py
        - src/gompst/robot/specific_force.py
        - stages/evaluate.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/data/rawlog.py
        - src/gompst/io.py
        - src/gompst/planner/__init__.py
        - src/gompst/planner/trajectory.py
        - src/gompst/robot/collision.py
        - src/gompst/robot/ik.py
        - src/gompst/robot/interpolation.py
        - src/gompst/robot/model.py
        - src/gompst/experiments/cases.py
        - src/gompst/experiments/evaluate.py
        - src/gompst/experiments/batch.py
        - src/gompst/parallel
        - src/gompst/problem.py
        - src/gompst/cell
        - ${paths.problems}
        - data/${item}/plans/table
        - data/${item}/plans/table.csv
      params:
        - experiment.cell_backend
        - hardware
        - experiment.problems
        - experiment.masses_kg
        - experiment.baselines
        - experiment.gompst_variants
        - experiment.trials
        - experiment.workers
        - experiment.seed
        - planner.h
        - planner.d_safe
        - cells.${item}
        - robot
        - gripper
        - object
        - paths.problems
        - paths.plans
        - paths.evaluation
      outs:
        - data/${item}/evaluation/trials.csv
        - data/${item}/evaluation/summary.json
  report:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/report.py --regime ${item}
      deps:
        - src/gompst/hardware
        - src/gompst/data/augment.py
        - src/gompst/data/collect.py
        - src/gompst/data/ingest.py
        - src/gompst/data/label.py
        - stages/report.py
        - src/gompst/cell/calibration.py
        - src/gompst/cell/clearance.py
        - src/gompst/cell/executor.py
        - src/gompst/cell/lift.py
        - src/gompst/cell/params.py
        - src/gompst/cell/scene.py
        - src/gompst/cell/sensor.py
        - src/gompst/cell/simulate.py
        - src/gompst/cell/suction.py
        - src/gompst/data/rawlog.py
        - src/gompst/experiments/batch.py
        - src/gompst/parallel
        - src/gompst/problem.py
        - src/gompst/robot/collision.py
        - src/gompst/robot/ik.py
        - src/gompst/robot/interpolation.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/constraints/base.py
        - src/gompst/constraints/learned.py
        - src/gompst/constraints/suction.py
        - src/gompst/io.py
        - src/gompst/learn/mlp.py
        - src/gompst/learn/modelfile.py
        - src/gompst/planner/__init__.py
        - src/gompst/planner/trajectory.py
        - src/gompst/robot/model.py
        - src/gompst/robot/specific_force.py
        - src/gompst/experiments/cases.py
        - src/gompst/experiments/report.py
        - src/gompst/experiments/evaluate.py
        - src/gompst/experiments/readme_figures.py
        - src/gompst/experiments/figures.py
        - src/gompst/experiments/cell_targets.py
        - src/gompst/experiments/regime_map.py
        - data/${item}/plans/table
        - data/${item}/plans/table.csv
        - data/${item}/plans/grid.csv
        - data/${item}/evaluation/trials.csv
        - data/${item}/models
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
        - results/${item}/table1.md:
            cache: false
        - results/${item}/table1.tex:
            cache: false
        - results/${item}/table1_vs_paper.md:
            cache: false
        - results/${item}/table1.csv:
            cache: false
        - results/${item}/suction_grid.csv:
            cache: false
        - results/${item}/suction_grid.png:
            cache: false
        - results/${item}/success_vs_time.png:
            cache: false
        - results/${item}/example_boundary.png:
            cache: false
        - results/${item}/quoted.json:
            cache: false
      metrics:
        - results/${item}/metrics.json:
            cache: false
  # --- the regime map: the reduced chain at every level between two regimes (issue 14) ---------
  regime_map:
    cmd: python stages/regime_map.py
    deps:
      - stages/regime_map.py
      - stages/collect.py
      - stages/ingest.py
      - stages/label.py
      - stages/train.py
      - stages/analytic.py
      - stages/plan.py
      - stages/evaluate.py
      - src/gompst
      - ${paths.problems}
    params:
      - cells
      - seed
      - experiment
      - collect
      - ingest
      - label
      - model
      - planner
      - problem
      - robot
      - gripper
      - object
      - paths
    outs:
      - ${paths.regime_map}
      - ${paths.results_root}/regime_map.csv:
          cache: false
      - ${paths.results_root}/regime_map.png:
          cache: false
  # --- media: the example problem seen, per regime (video + multi-exposure stills) -----------
  media:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/media.py --regime ${item}
      deps:
        - stages/media.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/io.py
        - src/gompst/gl.py
        - src/gompst/problem.py
        - src/gompst/experiments/media.py
        - src/gompst/experiments/cases.py
        - src/gompst/cell
        - src/gompst/data/rawlog.py
        - src/gompst/constraints/base.py
        - src/gompst/constraints/suction.py
        - src/gompst/constraints/learned.py
        - src/gompst/planner/__init__.py
        - src/gompst/planner/trajectory.py
        - src/gompst/learn
        - src/gompst/robot
        - ${paths.problems}
        - data/${item}/plans/table
        - data/${item}/plans/table.csv
        - data/${item}/evaluation/trials.csv
        - data/${item}/models
      params:
        - media
        - experiment.example
        - experiment.seed
        - planner.h
        - planner.d_safe
        - cells.${item}
        - robot
        - gripper
        - object
        - paths.problems
        - paths.plans
        - paths.evaluation
        - paths.models
        - paths.analytic
        - paths.media
        - paths.results
      outs:
        - data/${item}/media/example.mp4
        - results/${item}/media/still_jgomp.png:
            cache: false
        - results/${item}/media/still_gompst_headline.png:
            cache: false
      metrics:
        - results/${item}/media/media.json:
            cache: false
  # --- the learned warm start of the planner (issue 21, docs/warm-start.md) --------------------
  warmstart_data:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/warmstart.py --regime ${item} data
      deps:
        - stages/warmstart.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/io.py
        - src/gompst/problem.py
        - src/gompst/experiments/warmstart_data.py
        - src/gompst/experiments/make_problems.py
        - src/gompst/experiments/cases.py
        - src/gompst/parallel
        - src/gompst/planner
        - src/gompst/constraints
        - src/gompst/robot
        - src/gompst/learn
        - ${paths.problems}
        - data/${item}/models/h1
        - data/${item}/models/h6
      params:
        - warmstart.data
        - experiment.workers
        - experiment.backend
        - ray
        - planner
        - problem
        - robot
        - gripper
        - object
        - paths.problems
        - paths.models
        - paths.warmstart
        - paths.results
      outs:
        - data/${item}/warmstart/plans.npz
        - results/${item}/warmstart/plans.csv:
            cache: false
        - results/${item}/warmstart/data_summary.json:
            cache: false
  warmstart:
    foreach: ${experiment.regimes}
    do:
      cmd: python stages/warmstart.py --regime ${item} train
      deps:
        - stages/warmstart.py
        - src/gompst/config.py
        - src/gompst/kernels.py
        - src/gompst/pinned_kernels.py
        - src/gompst/inputfiles.py
        - src/gompst/io.py
        - src/gompst/problem.py
        - src/gompst/experiments/warmstart_data.py
        - src/gompst/experiments/make_problems.py
        - src/gompst/experiments/cases.py
        - src/gompst/parallel
        - src/gompst/planner
        - src/gompst/constraints
        - src/gompst/robot
        - src/gompst/learn
        - ${paths.problems}
        - data/${item}/models/h1
        - data/${item}/models/h6
        - data/${item}/warmstart/plans.npz
      params:
        - warmstart
        - planner.t_step_s
        - robot
        - problem.names
        - paths.problems
        - paths.models
        - paths.warmstart
        - paths.results
      outs:
        - data/${item}/warmstart/model.pt
        - data/${item}/warmstart/model.json
        - results/${item}/warmstart/horizon.png:
            cache: false
      metrics:
        - results/${item}/warmstart/metrics.json:
            cache: false
