schema_version: 1
joint_rate_hz: 125.0
pressure_rate_hz: 167.0
