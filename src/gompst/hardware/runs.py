"""The cell's two runs on a UR arm: the data-collection lift and a trajectory's execution.

:func:`run_lift` is the cell's lift sequence (:mod:`gompst.cell.lift`) on :class:`URCell`: grasp
at the start (vacuum on, wait for steady vacuum), ``pre_motion_s`` at rest, the Ruckig lift on the
IK path (the cell's :class:`LiftRunner` setpoints at the controller period), the cell's hold at
the top (all recorded), then — not recorded — the same path down at ``lift.lower_a_max`` /
``lower_j_max`` and the release (vacuum off, ``vacuum.release_s``). After a drop seen by the
pressure rule the operator is asked to re-place the block (``after_drop: ask``) or the run ends
(``stop``). :func:`run_execution` executes a trajectory once per trial the same way (grasp at
its start, stream, the cell's execute hold, release at the goal). Each writes a raw log with
``source: hardware``, the pressure rule's verdict in ``meta.extra.pressure_loss``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gompst.cell.executor import Outcome, TrialResult, resample
from gompst.cell.lift import LiftRequest, LiftRunner
from gompst.data.rawlog import JointLimits, RawLogMeta, write_raw_log
from gompst.hardware.ur import MotionPlan, Recording, URCell, check_setpoint_limits, now_iso


class DropStop(RuntimeError):
    """``after_drop: stop``: a block was dropped and the session ends."""


@dataclass(frozen=True)
class HardwareLiftResult:
    """One lift on the arm: the pressure rule's ``failed``/``status``/``t_loss_s`` (from the
    motion start), the log folder, or, for a dry run, only ``plan``."""

    failed: bool | None
    status: str
    t_loss_s: float | None
    motion_time_s: float
    log_dir: Path | None
    plan: MotionPlan

    def to_dict(self) -> dict[str, Any]:
        return {
            "failed": self.failed,
            "status": self.status,
            "t_loss_s": self.t_loss_s,
            "motion_time_s": round(self.motion_time_s, 4),
            "log_dir": None if self.log_dir is None else str(self.log_dir),
        }


def _finite_or_none(value: Any) -> float | None:
    return None if value is None or not np.isfinite(value) else float(value)


def _write(
    cell: URCell,
    rec: Recording,
    extra: dict[str, Any],
    parent: Path,
    lift_id: str,
    fields: dict[str, Any],
) -> Path:
    joints, pressure = cell.raw_log_tables(rec)
    meta = RawLogMeta(
        lift_id=lift_id,
        source="hardware",
        robot=fields["robot"],
        gripper=fields["gripper"],
        mass_kg=float(fields["mass_kg"]),
        grasp_angle_deg=float(fields["grasp_angle_deg"]),
        a_max=float(fields["a_max"]),
        j_max=float(fields["j_max"]),
        started_at=now_iso(),
        seed=None,
        t_motion_start_s=rec.t_motion_start_s,
        extra={
            **fields.get("extra", {}),
            **extra,
            "t_motion_end_s": rec.t_motion_end_s,
            "controller_hz": cell.settings.controller_hz,
        },
    )
    return write_raw_log(
        parent / lift_id, meta, joints, pressure, limits=JointLimits.from_robot(cell.robot)
    )


def _verdict_writer(cell: URCell, lift_id: str, fields: dict[str, Any]):
    def write(rec: Recording, extra: dict[str, Any], parent: Path) -> Path:
        extra = {**extra, "pressure_loss": cell.judge(rec)}
        return _write(cell, rec, extra, Path(parent), lift_id, fields)

    return write


def _after_release(cell: URCell, dropped: bool) -> None:
    if not dropped:
        return
    if cell.settings.after_drop == "stop":
        raise DropStop("the block was dropped (after_drop: stop): the session ends")
    cell.operator("the block was dropped: re-place it under the gripper, then press Enter")


def run_lift(
    cell: URCell,
    runner: LiftRunner,
    request: LiftRequest,
    log_dir: Path | None,
    *,
    dry_run: bool = False,
    move_to_start: bool = False,
) -> HardwareLiftResult:
    """One data-collection lift on the arm (module docstring). Raises
    :class:`gompst.hardware.ur.HardwareInputError` before motion, :class:`RunAborted` during
    it, :class:`GraspRefused` without a steady vacuum, :class:`DropStop` (``after_drop: stop``)."""
    request.validate()
    period = cell.period_s
    sp = runner.setpoints(request, period)
    lower_request = LiftRequest(
        request.mass_kg,
        request.grasp_angle_deg,
        cell.settings.lift.lower_a_max,
        cell.settings.lift.lower_j_max,
        request.seed,
    )
    lower = runner.setpoints(lower_request, period, lower=True)
    check_setpoint_limits(lower, cell.robot, cell.settings.limit_tolerance)
    plan = cell.prepare(sp, request.mass_kg, move_to_start, dry_run)
    if dry_run:
        return HardwareLiftResult(None, "dry_run", None, sp.duration_s, None, plan)
    fields = {
        "robot": runner.robot_name,
        "gripper": runner.gripper_name,
        "mass_kg": request.mass_kg,
        "grasp_angle_deg": request.grasp_angle_deg,
        "a_max": request.a_max,
        "j_max": request.j_max,
        "extra": {"kind": "lift"},
    }
    writer = _verdict_writer(cell, request.lift_id, fields)
    rec, out = cell.run_motion(sp, runner.cell.lift.hold_s, writer, log_dir, request.lift_id)
    verdict = cell.judge(rec)
    _lower_and_release(cell, lower.q)
    _after_release(cell, verdict["failed"])
    return HardwareLiftResult(
        verdict["failed"],
        verdict["status"],
        _finite_or_none(verdict["t_loss_s"]),
        sp.duration_s,
        out,
        plan,
    )


def _lower_and_release(cell: URCell, lower_q: np.ndarray | None) -> None:
    if lower_q is not None:
        cell.stream(lower_q, None)
    cell.vacuum_off()
    cell.hold(
        lower_q[-1] if lower_q is not None else cell.receive.getActualQ(),
        cell.settings.vacuum.release_s,
        None,
    )
    cell.stop_servo()


def trajectory_setpoints(cell: URCell, traj: Any) -> Any:
    """The trajectory resampled at the controller period (the cell's quintic Hermite)."""
    return resample(traj, cell.period_s)


def grasp_angle_deg(cell: URCell, q: np.ndarray) -> float:
    """Angle [deg] between the suction normal (tool z) and gravity at ``q`` (0 = top-down)."""
    rot = np.asarray(cell.robot.tool_pose(q).rotation)
    z = rot[:, 2]
    return float(np.degrees(np.arccos(np.clip(-z[2], -1.0, 1.0))))


def tool_acceleration_peaks(cell: URCell, sp: Any) -> tuple[float, float]:
    """Peak tool-origin acceleration [m/s²] and jerk [m/s³] of the setpoints (finite
    differences of the tool positions): the ``a_max``/``j_max`` of an executed trajectory's log."""
    pos = np.array([np.asarray(cell.robot.tool_pose(q).translation) for q in sp.q])
    h = sp.period_s
    if len(pos) < 4:
        return 1e-6, 1e-6
    acc = np.diff(pos, n=2, axis=0) / h**2
    jerk = np.diff(pos, n=3, axis=0) / h**3
    return max(float(np.linalg.norm(acc, axis=1).max()), 1e-6), max(
        float(np.linalg.norm(jerk, axis=1).max()), 1e-6
    )


def run_execution(
    cell: URCell,
    traj: Any,
    mass_kg: float,
    trials: int,
    hold_s: float,
    log_dir: Path | None,
    *,
    name: str = "trajectory",
    robot_name: str = "ur5",
    dry_run: bool = False,
    move_to_start: bool = False,
) -> tuple[list[TrialResult], MotionPlan]:
    """Execute ``traj`` ``trials`` times (module docstring). A trial's outcome is DROPPED when
    the pressure rule sees a loss (``t_fail_s`` its loss time from the motion start), else HELD
    (collisions and torques are the controller's: a protective stop aborts the run). Raises as
    :func:`run_lift`; ``dry_run`` returns ``([], plan)`` after the checks."""
    sp = trajectory_setpoints(cell, traj)
    plan = cell.prepare(sp, mass_kg, move_to_start, dry_run)
    if dry_run:
        return [], plan
    angle = grasp_angle_deg(cell, sp.q[0])
    a_peak, j_peak = tool_acceleration_peaks(cell, sp)
    results = []
    for trial in range(int(trials)):
        if trial:
            cell.prepare(sp, mass_kg, move_to_start, dry_run=False)
        lift_id = f"exec_{name}_m{mass_kg:.3f}_t{trial}"
        fields = {
            "robot": robot_name,
            "gripper": cell.robot.gripper.name,
            "mass_kg": mass_kg,
            "grasp_angle_deg": min(angle, 90.0),
            "a_max": a_peak,
            "j_max": j_peak,
            "extra": {"kind": "execute", "trajectory": name, "trial": trial},
        }
        writer = _verdict_writer(cell, lift_id, fields)
        rec, _ = cell.run_motion(sp, hold_s, writer, log_dir, lift_id)
        verdict = cell.judge(rec)
        failed = bool(verdict["failed"])
        t_loss = _finite_or_none(verdict["t_loss_s"])
        results.append(
            TrialResult(
                outcome=Outcome.DROPPED if failed else Outcome.HELD,
                trial=trial,
                seed=(0, trial),
                t_fail_s=t_loss if failed else None,
                collided_with=None,
                t_collision_s=None,
                saturated_steps=0,
                max_torque_ratio=float("nan"),
                tracking_error_rad=_tracking_error(rec, sp),
                motion_time_s=sp.duration_s,
                t_drop_s=t_loss if failed else None,
            )
        )
        cell.vacuum_off()
        cell.hold(sp.q[-1], cell.settings.vacuum.release_s, None)
        cell.stop_servo()
        # the operator carries the block back to the start and the arm returns there with moveJ
        if trial + 1 < trials:
            cell.operator(
                f"trial {trial} done ({'dropped' if failed else 'held'}): place the block at the "
                "start, then press Enter"
            )
            move_to_start = True
    return results, plan


def _tracking_error(rec: Recording, sp: Any) -> float:
    """Max |q_actual − q_setpoint| over the motion (samples matched by period index)."""
    t = np.asarray(rec.joint_t)
    q = np.asarray(rec.q)
    k = np.round((t - rec.t_motion_start_s) / sp.period_s).astype(int)
    ok = (k >= 0) & (k < sp.q.shape[0])
    if not ok.any():
        return float("nan")
    return float(np.abs(q[ok] - sp.q[k[ok]]).max())


__all__ = [
    "DropStop",
    "HardwareLiftResult",
    "run_execution",
    "run_lift",
]
