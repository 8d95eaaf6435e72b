# The paper's three transport problems (§5): pick and place 0.8, 0.9, 1.0 m apart horizontally,
# a box obstacle between them that the motion must lift over, top-down grasp, a table below.
# The files in `paths.problems` are generated from `generate` by `python -m gompst.experiments.make_problems`
# (schema: docs/problem-schema.md) and committed; the planner and the cell read the files.
names: [transport_0.8m, transport_0.9m, transport_1.0m]
generate:
  separations_m: [0.8, 0.9, 1.0]
  pick_x_m: 0.45                  # pick at (x, -sep/2), place at (x, +sep/2), world frame
  table:                          # work surface; its top (z = 0) is the robot's mounting plane
    center: [0.35, 0.0, -0.05]
    size: [1.5, 2.0, 0.1]
  obstacle:                       # wall between pick and place, across the swing arc
    center_xy: [0.65, 0.0]
    size: [0.6, 0.1, 0.25]        # x extent, thickness (y), height
  lift_clearance_m: 0.02          # block bottom above the table at start and goal (tallest block)
  clearance_margin_m: 0.01        # every (arm|gripper|block) x obstacle distance at start/goal
  via_clearance_m: 0.05           # block bottom above the obstacle top at the Ruckig via point
