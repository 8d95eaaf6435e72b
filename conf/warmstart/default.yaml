# The learned warm start of the planner (issue 21; docs/warm-start.md): seeded GOMP-ST plans of
# random transport requests in the paper's cell (gompst.experiments.warmstart_data), and the
# network that guesses a plan from its request (gompst.learn.warmstart). Stage `warmstart@<regime>`.
data:                          # gompst.experiments.warmstart_data.WarmStartDataSettings
  problems: 400                # random problems drawn (the first `held_back` are the test set)
  held_back: 40                # ... never trained on; the warm start's figures are measured on them
  paper_requests: 48           # requests on the paper's three problems (training: a subset, not all)
  seed: 20261224
  pick_x_m: [0.35, 0.55]       # pick tool position (world x, y; m): the paper picks at x 0.45,
  pick_y_m: [-0.55, -0.35]     # ... y -0.4 / -0.45 / -0.5
  place_x_m: [0.35, 0.55]      # place on the other side of the wall (paper: y 0.4 / 0.45 / 0.5)
  place_y_m: [0.35, 0.55]
  reverse_fraction: 0.5        # share of draws planned from the place side to the pick side
  mass_kg: [1.3, 1.8]          # Table 1's masses 1.3-1.7 kg and a margin
  d_safe: [0.05, 0.95]         # Table 1's thresholds span 0.05-0.95
  h_values: [1, 6]             # histories of the regime's GOMP-ST models (Table 1's columns)
  max_redraws: 50              # consecutive draws the problem generator may reject
net:                           # gompst.learn.warmstart.WarmStartTrainConfig
  knots: 16                    # path samples at tau = k / 17 (the plans have 40-80 waypoints)
  hidden_sizes: [128, 128]
  epochs: 1000                 # full batch (a few hundred plans); the best epoch was ~300 of 3000
  learning_rate: 0.003
  weight_decay: 1.0e-5
  validation_fraction: 0.15    # of the training plans: picks the epoch, calibrates the offset
  horizon_quantile: 0.75       # predicted horizons meant to be >= the answer (a short guess costs
                               # a failed SQP and a regrowth; a long one a cheap warm step down)
  seed: 7
