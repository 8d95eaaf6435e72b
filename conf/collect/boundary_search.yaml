masses_kg: ${object.train_masses_kg}
grasp_angles_deg: [0, 30, 45, 60, 90]
workers: 2
