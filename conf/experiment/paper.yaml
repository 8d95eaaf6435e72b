# @package _global_
# Paper scale: the default experiment, what `dvc repro` regenerates.
experiment_name: paper

# Table 1 of the paper and its suction-grid figure, in the virtual cell (read by the plan,
# evaluate and report stages; see docs/experiments.md). Other groups add their paper-scale keys
# below this block.
experiment:
  # Regimes of the virtual cell (conf/cell/<name>.yaml): every stage from cell_calibration to
  # report runs once per regime (dvc.yaml foreach). The first is the headline: the one that
  # results/README.md leads with and that `gompst lift/execute` use unless told otherwise.
  regimes: [paper, strong]
  problems: ${problem.names}
  masses_kg: ${object.test_masses_kg}       # Table 1 rows; 1.6 kg is never in training
  baselines: [jgomp, gompfit-unimodal, gompfit-multimodal, uod-toppra, uod-toppra-multimodal]
  # GOMP-ST columns of Table 1, (h, d_safe). The headline GOMP-ST configuration is
  # (planner.h, planner.d_safe): it is added as a column if not listed here, and the speedup over
  # multimodal GOMP-FIT is computed for it (so `-S planner.d_safe=0.95` is an ablation).
  gompst_variants:
    - {h: 1, d_safe: 0.50}
    - {h: 6, d_safe: 0.05}
    - {h: 6, d_safe: 0.50}
    - {h: 6, d_safe: 0.95}
  trials: 5                                 # executions per trajectory in the cell (paper: 5)
  # Robot of collect/evaluate: `virtual` (the MuJoCo cell) or `ur` (a real UR arm through ur_rtde,
  # conf/hardware/ur.yaml, docs/hardware.md; one arm: workers must be 1). Not experiment.backend,
  # which chooses where the work runs.
  cell_backend: virtual
  workers: 2                                # planning / evaluation processes (spawn)
  backend: local                            # where batches run: local (processes) | ray (the `ray` group)
  seed: ${seed}
  grid:                                     # the paper's suction-grid figure, GOMP-ST
    h: 6
    d_safe: [0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95]
    masses_kg: [1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2]
    problems: [transport_0.9m]
  # Calibration targets R1-R3 of each regime's cell (stage cell_targets, results/cell/README.md):
  # the paper's observations of its gripper under its baselines' motions, never a GOMP-ST result.
  cell_targets:
    trials: 5                               # per (problem, mass, speed), like Table 1
    seed: 7                                 # the calibration's own trial seeds (not experiment.seed)
    hold_s: 10.0                            # R1: static top-down hold ...
    hold_masses_kg: [1.3, 1.5, 1.7, 2.0]    # ... of every training mass ...
    randomised_cells: 8                     # ... in this many randomised cells
    slow_ratios: {1.3: 1.70, 1.5: 2.09, 1.6: 2.09, 1.7: 3.29}  # R3: paper multimodal / J-GOMP time
    drop_at_least: 0.8                      # R2: J-GOMP drops at least this fraction per mass
    hold_at_least: 0.9                      # R3: slowed J-GOMP holds at least this fraction
  # The regime map (stage regime_map, results/regime_map.png): the cell moved in `levels` equal
  # steps from `from` to `to`, the whole chain run at every level at the reduced scale below.
  regime_map:
    from: paper
    to: strong
    levels: 5
    overrides:                              # merged over the composed parameters, per level
      collect: {passes: 1, grasp_angles_deg: [0, 45, 90]}
      label: {h_values: [6]}
      model: {architectures: ["64x64"]}
      experiment:
        masses_kg: [1.3, 1.5, 1.7]
        baselines: [jgomp, gompfit-multimodal]
        gompst_variants: [{h: 6, d_safe: 0.05}, {h: 6, d_safe: 0.50}]
        trials: 3
  example:                                  # trajectory drawn against the learned boundary
    problem: transport_0.8m
    mass_kg: 1.5
