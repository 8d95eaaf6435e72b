# A real UR arm through ur_rtde (src/gompst/hardware, docs/hardware.md): used when
# experiment.cell_backend is `ur` (stages collect/evaluate) or `gompst lift/execute --backend ur`.
# The virtual cell never reads this group. Every value is the lab's to check before a session.
robot_ip: ""                   # the controller's address; empty: give it with --robot-ip
controller_hz: 125             # RTDE/servoJ rate: 125 Hz on a CB3 (the paper's UR5), 500 Hz e-Series
servo:
  # servoJ(q, speed, acceleration, time, lookahead_time, gain). UR's script manual: speed and
  # acceleration are not used by servoj in current controller versions (passed as given);
  # time = one controller period (set from controller_hz, one target per period).
  speed_rad_s: 0.5
  acceleration_rad_s2: 0.5
  # lookahead_time in [0.03, 0.2] s: the controller's smoothing of the target stream; it trades
  # tracking lag for smoothness. 0.05 s is ~6 periods at 125 Hz: short against the paper's 1-2 s
  # motions and their 24 ms planner step, so the executed timing stays the planned one.
  lookahead_s: 0.05
  # gain in [100, 2000]: the proportional gain of the position servo; 500 tracks a time-optimal
  # plan closely on a UR5 without the oscillation seen near 2000 (ur_rtde examples use 300-600).
  gain: 500.0
vacuum:
  digital_output: 0            # standard digital output that switches the ejector's valve (high = on)
  steady_window_s: 0.2         # vacuum is steady when the readings of the last 0.2 s ...
  steady_tolerance_kpa: 1.0    # ... span less than 1 kPa ...
  min_vacuum_kpa: 5.0          # ... at least this far below ambient (label.detector.min_vacuum_kpa)
  timeout_s: 5.0               # no steady vacuum in 5 s: the grasp is refused (operator re-places)
  release_s: 0.5               # valve off this long before the arm moves away after a release
pressure:
  port: /dev/ttyACM0           # the microcontroller's serial device (a /dev/serial/by-id/ link is safer)
  baud: 115200
  timeout_s: 0.5               # no valid reading for this long: the sensor is stalled, the run stops
  reconnect_s: 2.0             # a lost port is reopened for up to this long before giving up
payload:
  gripper_mass_kg: 0.60        # gripper, manifold, sensor and cups on the flange (weigh yours)
  gripper_cog_m: [0.0, 0.0, 0.05]  # its centre of gravity in the flange (tool0) frame
# A time-optimal plan must run at 100 %: the speed slider (RTDE speed_scaling) must be 1.0 within
# this tolerance before and during every motion, else the run stops with a message.
speed_scaling_tolerance: 0.001
start_tolerance_rad: 0.01      # actual joints vs the trajectory's first waypoint (moveJ only with --move-to-start)
move_to_start:                 # the moveJ that --move-to-start allows
  speed_rad_s: 0.3
  acceleration_rad_s2: 0.5
limit_tolerance: 0.02          # resampled setpoints may exceed |qd|, |qdd| limits by this fraction (round-off)
pre_motion_s: 0.3              # servo at the start this long (recorded) before the motion: the label rule's baseline
lift:
  # the cell's lift sequence on the arm: grasp, steady vacuum, the Ruckig lift of conf/cell lift
  # geometry, hold (cell lift.hold_s), lower along the same path at these gentle limits, release
  lower_a_max: 1.0             # m/s²
  lower_j_max: 10.0            # m/s³
after_drop: ask                # ask: the operator re-places the block (Enter) before the next lift; stop: end the run
