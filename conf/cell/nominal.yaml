timestep_s: 0.0005
