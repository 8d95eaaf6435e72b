hidden_sizes: [[64, 64], [128, 128]]
epochs: 30
batch_size: 4096
learning_rate: 0.001
weight_decay: 0.0
