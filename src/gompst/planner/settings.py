"""The planner's settings: the ``planner`` config group as a typed object.

Built by ``gompst.config.settings(params, "planner", PlannerSettings)``; every value and the
reason for it lives in ``conf/planner/default.yaml`` (the dataclasses carry no defaults).
"""

from __future__ import annotations

from dataclasses import dataclass

from gompst.planner.sqp import SQPSettings

__all__ = ["PlannerSettings", "SQPSettings", "UODToppraSettings"]


@dataclass(frozen=True)
class UODToppraSettings:
    """The up-over-down + TOPP-RA baseline (``planner.uod_toppra.*``,
    :mod:`gompst.planner.uod_toppra`).

    Path: the clearance height is the highest obstacle top plus the held block's height plus
    ``clearance_m`` (m), raised by ``clearance_step_m`` up to ``max_raises`` times until the path
    is collision-free; ``vertical_points`` IK waypoints inside each vertical segment;
    ``check_samples`` configurations of the spline are collision-checked. Timing:
    ``gridpoints`` TOPP-RA path intervals; the suction polytope of ``polytope_polar`` meridian
    rays × ``polytope_azimuths`` points per ring (:mod:`gompst.constraints.suction_polytope`);
    the path parameter is box-filtered over a window chosen in steps of ``smoothing_step_s`` up
    to ``max_smoothing_s`` (s) to bound jerk, and the time law slowed by ``slow_down`` (> 1) per
    failed independent check. Raises ``ValueError`` for a value out of range.
    """

    clearance_m: float
    clearance_step_m: float
    max_raises: int
    vertical_points: int
    check_samples: int
    gridpoints: int
    polytope_polar: int
    polytope_azimuths: int
    smoothing_step_s: float
    max_smoothing_s: float
    slow_down: float

    def __post_init__(self) -> None:
        for name in ("clearance_m", "clearance_step_m", "smoothing_step_s", "max_smoothing_s"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"'uod_toppra.{name}' must be > 0, got {getattr(self, name)}")
        for name, low in (
            ("max_raises", 0),
            ("vertical_points", 0),
            ("check_samples", 2),
            ("gridpoints", 2),
            ("polytope_polar", 2),
            ("polytope_azimuths", 3),
        ):
            if getattr(self, name) < low:
                raise ValueError(f"'uod_toppra.{name}' must be >= {low}, got {getattr(self, name)}")
        if not self.slow_down > 1.0:
            raise ValueError(f"'uod_toppra.slow_down' must be > 1, got {self.slow_down}")


@dataclass(frozen=True)
class PlannerSettings:
    """Planner knobs (``planner.*``).

    ``t_step_s``: waypoint spacing (s) of a request that gives none. ``d_safe`` / ``h``: the
    headline GOMP-ST threshold and model history length — the default ``d_safe`` of a
    ``gompst plan`` request, and the headline column of the experiment (the planner itself takes
    the model file and reads ``h`` from its card). ``collision_margin_m`` (m) and
    ``pairs_per_waypoint``: the collision rows; ``collision_check_period_s`` (s, dividing every
    request's ``t_step``): the period of the interpolated setpoint stream on which the rows and
    the final check keep the margin (None: the waypoints only). ``max_motion_time_s`` (s) caps
    the horizon search; ``horizon_growth`` (> 1), ``horizon_gallop``, ``cold_retries`` and
    ``warm_from_failures`` steer it (:func:`gompst.planner.horizon.search_horizon`);
    ``reference_start``, ``scaled_estimate`` and ``min_acceleration_estimate`` choose its start
    (:mod:`gompst.planner.horizon`). ``capacity_block``: waypoints of a compiled QP come in
    multiples of it. ``solver`` must be ``CLARABEL``; ``solver_options`` go to every QP solve.
    ``sqp``: :class:`~gompst.planner.sqp.SQPSettings`; ``uod_toppra``: the TOPP-RA baseline's
    :class:`UODToppraSettings`. Raises ``ValueError`` for a value out of
    range.
    """

    t_step_s: float
    d_safe: float
    h: int
    collision_margin_m: float
    pairs_per_waypoint: int
    collision_check_period_s: float | None
    max_motion_time_s: float
    horizon_growth: float
    capacity_block: int
    reference_start: bool
    warm_from_failures: bool
    horizon_gallop: bool
    scaled_estimate: bool
    min_acceleration_estimate: bool
    cold_retries: int
    solver: str
    solver_options: dict
    sqp: SQPSettings
    uod_toppra: UODToppraSettings

    def __post_init__(self) -> None:
        if self.solver != "CLARABEL":
            raise ValueError(
                f"'solver' must be CLARABEL, got {self.solver!r} (OSQP was measured unreliable on "
                "these QPs: docs/planner.md)"
            )
        if not self.horizon_growth > 1.0:
            raise ValueError(f"'horizon_growth' must be > 1, got {self.horizon_growth}")
        if not self.t_step_s > 0.0:
            raise ValueError(f"'t_step_s' must be > 0, got {self.t_step_s}")
        if not 0.0 <= self.d_safe < 1.0:
            raise ValueError(f"'d_safe' must be in [0, 1), got {self.d_safe}")
        for name in ("h", "pairs_per_waypoint", "capacity_block"):
            if getattr(self, name) < 1:
                raise ValueError(f"'{name}' must be >= 1, got {getattr(self, name)}")
        period = self.collision_check_period_s
        if period is not None and not period > 0.0:
            raise ValueError(f"'collision_check_period_s' must be > 0 or null, got {period}")
        if self.cold_retries < 0:
            raise ValueError(f"'cold_retries' must be >= 0, got {self.cold_retries}")
