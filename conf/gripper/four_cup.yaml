# Datasheet description of the 4-cup vacuum gripper (what the planner and the analytic models may
# know). The virtual cell's hidden deformation / leak parameters live in conf/cell/, not here.
name: four_cup_30mm
cup_diameter_m: 0.030          # Ø30 mm flat elastodur cups (paper §5)
cup_effective_diameter_m: 0.026 # effective sealing diameter (inner lip), datasheet convention
cup_spacing_m: 0.060           # cups at the corners of a 60 mm square (centre-to-centre)
cup_height_m: 0.012            # unloaded cup height, plate face to lip
plate_offset_m: 0.045          # tool0 flange face to the cup plate face (adapter + plate)
plate_thickness_m: 0.010
plate_size_m: 0.090            # square plate side
vacuum_kpa_gauge: 30.0         # datasheet vacuum level at the cups, gauge (below atmosphere)
friction_mu: 0.6               # lip-on-steel static friction (datasheet range 0.5-0.7)
mass_kg: 0.35                  # gripper mass (plate, cups, manifold)
