# Steel blocks of the paper (rounded masses). The block's footprint is fixed; its height follows
# from the mass and the density of steel.
density_kg_m3: 7850.0
footprint_m: [0.100, 0.100]    # x, y side lengths of the grasped face
train_masses_kg: [1.3, 1.5, 1.7, 2.0]
test_masses_kg: [1.3, 1.5, 1.6, 1.7]
all_masses_kg: [1.3, 1.5, 1.6, 1.7, 2.0, 2.2]
default_mass_kg: 1.5
