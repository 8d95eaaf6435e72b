# UR5 (CB3) as loaded from example-robot-data's URDF; position and velocity limits come from the
# model. Acceleration and jerk limits are not published by Universal Robots: see
# docs/robot-limits.md for how these values were chosen and checked.
name: ur5
control_period_s: 0.008        # CB3 controller / RTDE rate, 125 Hz
tool_frame: suction_tool       # frame at the centre of the cup-lip plane, z along the suction normal
flange_frame: tool0
effort_limit_nm: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
velocity_limit_rad_s: [3.14159, 3.14159, 3.14159, 3.14159, 3.14159, 3.14159]
# Within the torque-derived simultaneous capacity with the 2.2 kg block held (benchmarks/robot_limits.py:
# >= 17.5, 8.5, 19, 29, 33, 500 rad/s^2); Ruckig motions of the problems peak at 54 % torque.
acceleration_limit_rad_s2: [8.0, 8.0, 8.0, 12.0, 12.0, 12.0]
# A full acceleration ramp in 0.1 s (12.5 controller periods); a choice, not a published value.
jerk_limit_rad_s3: [80.0, 80.0, 80.0, 120.0, 120.0, 120.0]
# Home configuration used for IK seeds and as the default lift start (rad).
home_q: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
