# The learned suction constraint g_theta (paper §4.2-4.3) and the analytic baselines (§4.4).
# Training sweep (dvc.yaml `train`, a matrix): every h in label.h_values x every architecture.
# An architecture is named by its hidden layer widths, "64x64" = two ELU layers of 64.
architectures: ["64x64", "128x128"]
epochs: 60                 # upper bound; early stopping on the validation lifts' loss
patience: 10               # epochs without validation improvement before stopping (the lift-wise
                           # validation loss is noisy: ~1 failure window per lift)
batch_size: 4096
learning_rate: 0.001       # Adam
weight_decay: 0.0
validation_fraction: 0.15  # of the training lifts (whole lifts), for early stopping / selection
threads: 1                 # torch intra-op threads of the training stage
# `select_model@h` copies, per h, the architecture with the lowest validation loss to
# {paths.models}/h{h}/model.pt, the file the planner uses (never chosen on the test split).
analytic:
  vacuum: logs             # the models' cup vacuum: "logs" = the static level the pressure sensor
                           # read at rest in the collected lifts (as a lab would feed them), or
                           # "datasheet" = gripper.vacuum_kpa_gauge
  theta_max_deg: 120.0     # fit range of p(theta); the constraint holds p constant beyond it
  n_theta: 121
  a_grid_max_m_s2: 150.0   # magnitude grid of the boundary search
  a_grid_step_m_s2: 0.05
  azimuths_deg: [0.0, 15.0, 30.0, 45.0]  # worst case over the load's azimuth about the normal
  poly_order: 4
