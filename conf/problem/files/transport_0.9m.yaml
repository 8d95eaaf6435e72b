schema_version: 1
name: transport_0.9m
notes: Paper Sec. 5 transport, 0.9 m horizontal separation between pick and place, lifting over a 0.25
  m high wall; top-down suction grasp, block bottom 0.02 m above the table at start and goal (tallest
  block).
start_q: [-0.9577630667, -1.0000324063, 1.6893201419, -2.2600840624, -1.5707963268, 0.0]
goal:
  type: joint
  q: [0.6130332601, -1.0000324063, 1.6893201419, -2.2600840624, -1.5707963268, 0.0]
obstacles:
- name: table
  center: [0.35, 0.0, -0.05]
  size: [1.5, 2.0, 0.1]
  yaw_rad: 0.0
- name: obstacle
  center: [0.65, 0.0, 0.125]
  size: [0.6, 0.1, 0.25]
  yaw_rad: 0.0
object:
  footprint_m: [0.1, 0.1]
  density_kg_m3: 7850.0
metadata:
  generated_by: python -m gompst.experiments.make_problems
  separation_m: 0.9
  start_tool_position_m: [0.45, -0.45, 0.04802547770700637]
  goal_tool_position_m: [0.45, 0.45, 0.04802547770700637]
  tool_orientation: top-down (tool z = world -z), free yaw from IK
  masses_checked_kg: [1.3, 1.5, 1.6, 1.7, 2.0, 2.2]
  start_min_clearance_m: 0.02
  start_min_clearance_pair: block|table
  goal_min_clearance_m: 0.02
  goal_min_clearance_pair: block|table
  straight_joint_line_min_distance_m: -0.091627
  via_q: [-0.1723648949, -1.234413278, 1.2675978956, -1.6039809444, -1.5707963268, 0.0]
  via_min_clearance_m: 0.023959
  ruckig_direct_duration_s: 0.9927
  ruckig_via_stop_duration_s: 1.4692
