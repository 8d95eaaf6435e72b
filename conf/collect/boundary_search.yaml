# Self-supervised data collection: the boundary search of paper §4.3 (src/gompst/data/collect.py).
masses_kg: ${object.train_masses_kg}   # 1.3, 1.5, 1.7, 2.0 kg
grasp_angles_deg: [0, 30, 45, 60, 90]  # 0 = top-down, 90 = suction normal perpendicular to gravity
# Ruckig limits of the vertical lift along its path, geometric grids (the boundary spans decades
# of jerk). Walk: start at the lowest a_max/j_max, raise j_max until the pressure shows a failure,
# then lower j_max after a failure / raise a_max after a hold.
a_max_range: [2.0, 60.0]       # m/s^2
j_max_range: [10.0, 4000.0]    # m/s^3
n_a: 12
n_j: 12
spacing: log
passes: 4                      # walks per (mass, angle) (~2,350 lifts); pass p shifts the grid by p/passes steps
max_lifts_per_walk: null       # null: the walk's own bound (n_a + 2 n_j - 2)
workers: 2                     # worker processes (spawn); results do not depend on it
seed: ${seed}                  # per-lift seeds derive from it and the lift's grid indices
