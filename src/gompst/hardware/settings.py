"""Typed settings of a real UR cell: the ``hardware`` config group (``conf/hardware/ur.yaml``).

Built with ``gompst.config.settings(cfg, "hardware", URSettings)``; every value lives in
``conf/``, the dataclasses carry no defaults. Units SI (s, rad, kg, m, kPa gauge where named).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Controller rates of the UR families: CB3 125 Hz, e-Series 500 Hz.
CONTROLLER_RATES_HZ = (125, 500)
#: ur_rtde's accepted ranges of servoJ's lookahead_time [s] and gain (its own checks).
LOOKAHEAD_RANGE_S = (0.03, 0.2)
GAIN_RANGE = (100.0, 2000.0)
AFTER_DROP = ("ask", "stop")


@dataclass(frozen=True)
class ServoSettings:
    """servoJ's arguments except the target and the time (= one controller period)."""

    speed_rad_s: float
    acceleration_rad_s2: float
    lookahead_s: float
    gain: float

    def __post_init__(self) -> None:
        lo, hi = LOOKAHEAD_RANGE_S
        if not lo <= self.lookahead_s <= hi:
            raise ValueError(f"'servo.lookahead_s' must be in [{lo}, {hi}], got {self.lookahead_s}")
        lo, hi = GAIN_RANGE
        if not lo <= self.gain <= hi:
            raise ValueError(f"'servo.gain' must be in [{lo}, {hi}], got {self.gain}")
        if self.speed_rad_s <= 0 or self.acceleration_rad_s2 <= 0:
            raise ValueError("'servo.speed_rad_s' and 'servo.acceleration_rad_s2' must be > 0")


@dataclass(frozen=True)
class VacuumSettings:
    """The ejector's digital output and the steady-vacuum test of a grasp."""

    digital_output: int
    steady_window_s: float
    steady_tolerance_kpa: float
    min_vacuum_kpa: float
    timeout_s: float
    release_s: float

    def __post_init__(self) -> None:
        if not 0 <= self.digital_output <= 7:
            raise ValueError(f"'vacuum.digital_output' must be 0..7, got {self.digital_output}")
        for key in ("steady_window_s", "steady_tolerance_kpa", "min_vacuum_kpa", "timeout_s"):
            if not getattr(self, key) > 0:
                raise ValueError(f"'vacuum.{key}' must be > 0, got {getattr(self, key)}")
        if self.timeout_s < self.steady_window_s:
            raise ValueError("'vacuum.timeout_s' must be at least 'vacuum.steady_window_s'")
        if self.release_s < 0:
            raise ValueError(f"'vacuum.release_s' must be >= 0, got {self.release_s}")


@dataclass(frozen=True)
class PressurePortSettings:
    """The serial line of the pressure sensor (:class:`gompst.hardware.pressure.SerialPressure`)."""

    port: str
    baud: int
    timeout_s: float
    reconnect_s: float

    def __post_init__(self) -> None:
        if not self.port:
            raise ValueError("'pressure.port' must name the serial device")
        if self.baud <= 0 or self.timeout_s <= 0 or self.reconnect_s < 0:
            raise ValueError("'pressure.baud', 'pressure.timeout_s' must be > 0, reconnect_s >= 0")


@dataclass(frozen=True)
class PayloadSettings:
    """The gripper on the flange: mass [kg] and centre of gravity [m, tool0 frame]."""

    gripper_mass_kg: float
    gripper_cog_m: tuple[float, float, float]

    def __post_init__(self) -> None:
        if not 0 <= self.gripper_mass_kg <= 5.0:
            raise ValueError(
                f"'payload.gripper_mass_kg' must be in [0, 5], got {self.gripper_mass_kg}"
            )
        if len(self.gripper_cog_m) != 3:
            raise ValueError("'payload.gripper_cog_m' must be [x, y, z]")


@dataclass(frozen=True)
class MoveToStartSettings:
    """The moveJ to the trajectory's start (only with ``--move-to-start``)."""

    speed_rad_s: float
    acceleration_rad_s2: float

    def __post_init__(self) -> None:
        if not (0 < self.speed_rad_s <= 1.0 and 0 < self.acceleration_rad_s2 <= 2.0):
            raise ValueError("'move_to_start' speed must be in (0, 1] rad/s, acceleration (0, 2]")


@dataclass(frozen=True)
class HardwareLiftSettings:
    """The lift sequence's lowering limits (the lift itself uses the request's a_max, j_max)."""

    lower_a_max: float
    lower_j_max: float

    def __post_init__(self) -> None:
        if self.lower_a_max <= 0 or self.lower_j_max <= 0:
            raise ValueError("'lift.lower_a_max' and 'lift.lower_j_max' must be > 0")


@dataclass(frozen=True)
class URSettings:
    """The ``hardware`` group: one UR arm, its vacuum output and pressure sensor."""

    robot_ip: str
    controller_hz: int
    servo: ServoSettings
    vacuum: VacuumSettings
    pressure: PressurePortSettings
    payload: PayloadSettings
    speed_scaling_tolerance: float
    start_tolerance_rad: float
    move_to_start: MoveToStartSettings
    limit_tolerance: float
    pre_motion_s: float
    lift: HardwareLiftSettings
    after_drop: str

    def __post_init__(self) -> None:
        if self.controller_hz not in CONTROLLER_RATES_HZ:
            raise ValueError(
                f"'controller_hz' must be one of {list(CONTROLLER_RATES_HZ)} (CB3, e-Series), "
                f"got {self.controller_hz}"
            )
        if not 0 < self.speed_scaling_tolerance < 0.1:
            raise ValueError("'speed_scaling_tolerance' must be in (0, 0.1)")
        if not 0 < self.start_tolerance_rad <= 0.1:
            raise ValueError("'start_tolerance_rad' must be in (0, 0.1]")
        if not 0 <= self.limit_tolerance <= 0.1:
            raise ValueError("'limit_tolerance' must be in [0, 0.1]")
        if self.pre_motion_s < 0:
            raise ValueError("'pre_motion_s' must be >= 0")
        if self.after_drop not in AFTER_DROP:
            raise ValueError(
                f"'after_drop' must be one of {list(AFTER_DROP)}, got {self.after_drop!r}"
            )

    @property
    def period_s(self) -> float:
        """The controller period [s] (one servoJ target per period)."""
        return 1.0 / self.controller_hz
