names: [transport_0.8m, transport_0.9m, transport_1.0m]
