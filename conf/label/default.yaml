t_step_s: 0.024
h_values: [1, 6]
train_fraction: 0.8
epsilon: 0.05
augment_failure: 30
augment_success: 4
