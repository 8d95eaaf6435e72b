"""Execute a planned joint trajectory in the virtual cell for N seeded trials.

A trajectory file (``gompst.planner.trajectory.Trajectory``: waypoints ``(q, q̇, q̈)`` at
``t_step``) is resampled at the UR's 125 Hz command rate with quintic Hermite interpolation
(position, velocity and acceleration continuous and exact at every waypoint), checked against
the robot's joint position and velocity limits, and run once per trial with that trial's
physics drawn from ``conf/cell`` (``numpy.random.default_rng([seed, trial])``). The block is
held at the start configuration, the motion runs, then the last waypoint is held for
``hold_s`` so late failures show. With obstacles, every trial also reports its clearance
(:mod:`gompst.cell.clearance`): the smallest distance between the executed arm, gripper and held
block and the obstacles, so tracking error and block slip show against the plan's margin.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from gompst.cell.clearance import Clearance, ClearanceMeter, StepRecorder
from gompst.cell.lift import CellInputError
from gompst.cell.params import CellParams
from gompst.cell.scene import CellScene, build_scene
from gompst.cell.simulate import RunRecord, Setpoints, StepObserver, simulate
from gompst.robot.interpolation import stream_of
from gompst.robot.model import BlockSpec, RobotModel

DEFAULT_HOLD_S = 0.5
VELOCITY_TOLERANCE = 0.02  # fraction by which |q̇| may exceed the model's limit (round-off)


class Outcome(enum.Enum):
    """Primary outcome of a trial (``value`` is the lower-case name used in tables)."""

    HELD = "held"
    DROPPED = "dropped"
    COLLISION = "collision"
    TORQUE_SATURATION = "torque_saturation"


@dataclass(frozen=True)
class TrialResult:
    """One executed trial.

    ``outcome``: DROPPED if the block separated (``t_fail_s`` from the motion start: the grasp
    was lost, no cup holding; ``t_drop_s``: the drop confirmed, block 10 mm away), else
    COLLISION if arm, gripper or block touched an obstacle (``collided_with`` = (body, obstacle),
    ``t_collision_s``), else TORQUE_SATURATION if any commanded torque hit the UR5's limits, else
    HELD. A collision that happens before a drop makes the outcome COLLISION. ``clearance``: the
    executed bodies' smallest distance to the obstacles (its ``time_s`` from the motion start;
    None without obstacles).
    """

    outcome: Outcome
    trial: int
    seed: tuple[int, int]
    t_fail_s: float | None
    collided_with: tuple[str, str] | None
    t_collision_s: float | None
    saturated_steps: int
    max_torque_ratio: float
    tracking_error_rad: float
    motion_time_s: float
    t_drop_s: float | None = None
    clearance: Clearance | None = None

    @property
    def success(self) -> bool:
        return self.outcome is Outcome.HELD

    @property
    def min_clearance_m(self) -> float | None:
        return None if self.clearance is None else self.clearance.distance_m

    def to_dict(self) -> dict[str, Any]:
        return {
            "trial": self.trial,
            "outcome": self.outcome.value,
            "t_fail_s": self.t_fail_s,
            "t_drop_s": self.t_drop_s,
            "collided_with": list(self.collided_with) if self.collided_with else None,
            "t_collision_s": self.t_collision_s,
            "saturated_steps": self.saturated_steps,
            "max_torque_ratio": round(self.max_torque_ratio, 4),
            "tracking_error_rad": round(self.tracking_error_rad, 6),
            "min_clearance_m": self.min_clearance_m,
            "clearance_at": None
            if self.clearance is None
            else f"{self.clearance.body}|{self.clearance.obstacle}",
        }


def resample(traj: Any, period_s: float) -> Setpoints:
    """Quintic Hermite resampling of a trajectory's waypoints at ``period_s`` (from t = 0 to the
    end; the last setpoint is the last waypoint): :func:`gompst.robot.interpolation.stream_of`,
    the stream the planner's collision rows and feasibility check evaluate too."""
    _, pos, vel, acc = stream_of(traj.t_step_s, traj.q, traj.qd, traj.qdd, period_s)
    return Setpoints(period_s, pos, vel, acc)


def check_trajectory(traj: Any, robot: RobotModel) -> None:
    """Raise :class:`CellInputError` naming the waypoint and joint if the trajectory leaves the
    joint position limits or exceeds the velocity limits."""
    q = np.asarray(traj.q, dtype=float)
    qd = np.asarray(traj.qd, dtype=float)
    for name, arr in (("q", q), ("qd", qd), ("qdd", np.asarray(traj.qdd, dtype=float))):
        if arr.ndim != 2 or arr.shape[1] != 6 or not np.all(np.isfinite(arr)):
            raise CellInputError(f"trajectory field '{name}' must be finite (H+1, 6)")
    tol = 1e-6
    bad = np.argwhere((q < robot.q_min - tol) | (q > robot.q_max + tol))
    if len(bad):
        k, j = bad[0]
        raise CellInputError(
            f"trajectory field 'q': waypoint {k} joint {j} = {q[k, j]:.4f} rad outside "
            f"[{robot.q_min[j]:.4f}, {robot.q_max[j]:.4f}]"
        )
    limit = robot.qd_max * (1.0 + VELOCITY_TOLERANCE)
    bad = np.argwhere(np.abs(qd) > limit)
    if len(bad):
        k, j = bad[0]
        raise CellInputError(
            f"trajectory field 'qd': waypoint {k} joint {j} = {qd[k, j]:.4f} rad/s exceeds the "
            f"limit {robot.qd_max[j]:.4f}"
        )


class Executor:
    """Runs trajectories in the cell for one robot, cell and (optional) obstacle set."""

    def __init__(
        self,
        robot: RobotModel,
        cell: CellParams,
        obstacles: Sequence[Any] = (),
        footprint_m: tuple[float, float] = (0.100, 0.100),
        density_kg_m3: float = 7850.0,
        hold_s: float = DEFAULT_HOLD_S,
    ) -> None:
        self.robot = robot
        self.cell = cell
        self.obstacles = tuple(obstacles)
        self.footprint_m = (float(footprint_m[0]), float(footprint_m[1]))
        self.density = float(density_kg_m3)
        self.hold_s = float(hold_s)
        self._scenes: dict[float, CellScene] = {}
        self._meters: dict[float, ClearanceMeter] = {}

    def scene(self, mass_kg: float) -> CellScene:
        key = round(float(mass_kg), 6)
        if key not in self._scenes:
            block = BlockSpec.steel(key, self.footprint_m, self.density)
            self._scenes[key] = build_scene(self.robot, block, self.obstacles, self.cell)
        return self._scenes[key]

    def clearance_meter(self, mass_kg: float) -> ClearanceMeter | None:
        """The clearance meter of the block of ``mass_kg`` (None without obstacles)."""
        if not self.obstacles:
            return None
        key = round(float(mass_kg), 6)
        if key not in self._meters:
            block = BlockSpec.steel(key, self.footprint_m, self.density)
            self._meters[key] = ClearanceMeter(self.robot, block.size_m, self.obstacles)
        return self._meters[key]

    def run_trial(
        self,
        traj: Any,
        mass_kg: float,
        trial: int,
        seed: int,
        keep_record: bool = False,
        observer: StepObserver | None = None,
    ) -> tuple[TrialResult, RunRecord | None]:
        """Trial ``trial`` of ``traj`` (generator ``[seed, trial]``). ``keep_record`` runs the
        whole hold after a drop and returns the record; ``observer`` is passed to
        :func:`simulate` (it sees every physics step and cannot change the run)."""
        rng = np.random.default_rng([int(seed), int(trial)])
        physics = self.cell.sample_trial(rng)
        setpoints = resample(traj, self.cell.command_period_s)
        scene = self.scene(mass_kg)
        meter = self.clearance_meter(mass_kg)
        recorder = None if meter is None else StepRecorder(scene, observer)
        record = simulate(
            scene,
            physics,
            setpoints,
            rng,
            hold_after_s=self.hold_s,
            stop_after_failure_s=None if keep_record else 0.05,
            observer=observer if recorder is None else recorder,
        )
        t0 = record.motion_start_s
        clearance = None
        if meter is not None:
            # the block counts while it is held (until the grasp is lost)
            c = meter.measure(recorder, record.t_separation_s)
            if c is not None:
                # to 1 µm: the last digits (~1e-12 m, coal's GJK at its 1e-9 tolerance) were
                # measured to differ between worker layouts, and the trials table must not
                clearance = replace(c, distance_m=round(c.distance_m, 6), time_s=c.time_s - t0)
        t_fail = None if record.t_separation_s is None else record.t_separation_s - t0
        col = record.collision
        t_col = None if col is None else col[0] - t0
        if t_fail is not None and (t_col is None or t_col > t_fail):
            outcome, col, t_col = Outcome.DROPPED, None, None
        elif col is not None:
            outcome = Outcome.COLLISION
        elif record.saturated_steps > 0:
            outcome = Outcome.TORQUE_SATURATION
        else:
            outcome = Outcome.HELD
        result = TrialResult(
            outcome=outcome,
            trial=int(trial),
            seed=(int(seed), int(trial)),
            t_fail_s=t_fail,
            collided_with=None if col is None else (col[1], col[2]),
            t_collision_s=t_col,
            saturated_steps=record.saturated_steps,
            max_torque_ratio=record.max_torque_ratio,
            tracking_error_rad=record.tracking_error_rad,
            motion_time_s=setpoints.duration_s,
            t_drop_s=None if record.t_drop_s is None else record.t_drop_s - t0,
            clearance=clearance,
        )
        return result, (record if keep_record else None)

    def execute(self, traj: Any, mass_kg: float, trials: int, seed: int) -> list[TrialResult]:
        _check_mass(mass_kg)
        if isinstance(trials, bool) or not isinstance(trials, int | np.integer) or trials < 1:
            raise CellInputError(f"'trials' must be a positive integer, got {trials!r}")
        check_trajectory(traj, self.robot)
        return [self.run_trial(traj, mass_kg, k, seed)[0] for k in range(int(trials))]


def _check_mass(mass_kg: Any) -> None:
    from gompst.cell.lift import MASS_RANGE_KG

    if isinstance(mass_kg, bool) or not isinstance(mass_kg, int | float | np.floating):
        raise CellInputError(f"'mass_kg' must be a number, got {mass_kg!r}")
    if not (np.isfinite(mass_kg) and MASS_RANGE_KG[0] <= mass_kg <= MASS_RANGE_KG[1]):
        raise CellInputError(f"'mass_kg' must be in {list(MASS_RANGE_KG)} kg, got {mass_kg}")


def execute(
    traj: Any,
    robot: RobotModel,
    params: Any,
    mass_kg: float,
    trials: int = 5,
    seed: int = 0,
    problem: Any = None,
    obstacles: Sequence[Any] | None = None,
) -> list[TrialResult]:
    """Run ``traj`` in the cell ``trials`` times (contract of docs/architecture.md).

    Args:
        traj: a :class:`gompst.planner.trajectory.Trajectory`.
        robot: arm + gripper model.
        params: composed config (groups ``cell`` and ``object``) or a :class:`CellParams`.
        mass_kg: block mass.
        trials, seed: trial ``k`` uses ``numpy.random.default_rng([seed, k])``.
        problem: optional :class:`gompst.problem.Problem` (obstacles, block
            footprint and density).
        obstacles: boxes (``name``, ``center``, ``size``, ``yaw_rad``) if no ``problem``.
    """
    if isinstance(params, CellParams):
        cell, footprint, density = params, (0.1, 0.1), 7850.0
    else:
        cell = CellParams.from_config(params["cell"])
        footprint = tuple(params["object"]["footprint_m"])
        density = float(params["object"]["density_kg_m3"])
    obs: Sequence[Any] = obstacles or ()
    if problem is not None:
        obs = problem.obstacles
        footprint, density = problem.footprint_m, problem.density_kg_m3
    executor = Executor(robot, cell, obs, footprint, density, hold_s=cell.execute_hold_s)
    return executor.execute(traj, mass_kg, trials, seed)
