# @package _global_
# Paper scale: the default experiment, what `dvc repro` regenerates.
experiment_name: paper

# Table 1 of the paper and its suction-grid figure, in the virtual cell (read by the plan,
# evaluate and report stages; see docs/experiments.md). Other groups add their paper-scale keys
# below this block.
experiment:
  problems: ${problem.names}
  masses_kg: ${object.test_masses_kg}       # Table 1 rows; 1.6 kg is never in training
  baselines: [jgomp, gompfit-unimodal, gompfit-multimodal]
  # GOMP-ST columns of Table 1, (h, d_safe). The headline GOMP-ST configuration is
  # (planner.h, planner.d_safe): it is added as a column if not listed here, and the speedup over
  # multimodal GOMP-FIT is computed for it (so `-S planner.d_safe=0.95` is an ablation).
  gompst_variants:
    - {h: 1, d_safe: 0.50}
    - {h: 6, d_safe: 0.05}
    - {h: 6, d_safe: 0.50}
    - {h: 6, d_safe: 0.95}
  trials: 5                                 # executions per trajectory in the cell (paper: 5)
  workers: 2                                # planning / evaluation processes (spawn)
  seed: ${seed}
  grid:                                     # the paper's suction-grid figure, GOMP-ST
    h: 6
    d_safe: [0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95]
    masses_kg: [1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2]
    problems: [transport_0.9m]
  example:                                  # trajectory drawn against the learned boundary
    problem: transport_0.8m
    mass_kg: 1.5
