"""A real UR arm as the cell: the lift and the trajectory execution streamed with ``servoJ``.

The backend talks to three interfaces with ur_rtde's method names and signatures
(``RTDEControlInterface``, ``RTDEReceiveInterface``, ``RTDEIOInterface``; :data:`CONTROL_METHODS`
etc. list what it calls), handed in as a :class:`URInterfaces` by a factory: :func:`connect_ur_rtde`
opens the real ones for a robot IP, :mod:`gompst.hardware.simulated_ur` builds simulated ones
driven by the virtual cell's physics, so tests run this very code.

**Streaming.** Setpoints come from the cell's own code at the controller period (``hardware.
controller_hz``): the lift's Ruckig profile on the IK path (:class:`gompst.cell.lift.LiftRunner`),
a trajectory's quintic Hermite resampling (:func:`gompst.cell.executor.resample`). One target per
period: ``initPeriod``, safety checks, ``servoJ(q, speed, acceleration, period, lookahead, gain)``,
``waitPeriod``, then one receive sample (``timestamp``, ``actual_q``, ``actual_qd``) and the
pressure readings that arrived. The log clock is the controller's ``timestamp``; the pressure
source stamps readings with the backend's clock and they are moved onto the controller clock by
the median offset between the two over the run (one clock in the log).

**Before any motion** (:meth:`URCell.prepare`): joint position, speed and acceleration limits on
the resampled setpoints (the robot model's, +``limit_tolerance``); connection and safety mode;
the speed slider (``getSpeedScaling``) at 1.0; the actual joints at the first setpoint within
``start_tolerance_rad`` (else a ``moveJ`` there, only with ``move_to_start``); the payload
(gripper + block, mass-weighted centre of gravity in the flange frame) with ``setPayload``.
Any failure raises :class:`HardwareInputError` and nothing has moved. ``dry_run`` stops there.

**During motion** every period checks protective stop, emergency stop, the connection and the
speed slider; any of them ends the run (:class:`RunAborted`): ``servoStop``, ``stopScript``,
the vacuum left on (a held block is not dropped), the pressure source closed. What was recorded
is written as a complete raw log marked aborted (``meta.extra.aborted`` = the reason, the files
of the raw-log format, written atomically: temp folder + rename) under
``<log_dir>/.aborted/<lift_id>`` by :func:`write_aborted_log`. It is not validated as a lift (an
early stop has no lift to learn from, a stalled sensor's pressure ends early); ingest reads only
non-hidden folders, so an aborted run never enters the data, and the operator can inspect it.
"""

from __future__ import annotations

import datetime as dt
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gompst.cell.simulate import Setpoints
from gompst.hardware.pressure import PressureSource, PressureSourceError
from gompst.hardware.settings import URSettings
from gompst.robot.model import RobotModel

log = logging.getLogger(__name__)

#: Methods of each ur_rtde interface the backend calls (a test checks the real classes).
CONTROL_METHODS = (
    "servoJ",
    "servoStop",
    "stopScript",
    "moveJ",
    "setPayload",
    "initPeriod",
    "waitPeriod",
    "isConnected",
    "disconnect",
)
RECEIVE_METHODS = (
    "getActualQ",
    "getActualQd",
    "getTimestamp",
    "getSpeedScaling",
    "getSafetyMode",
    "isProtectiveStopped",
    "isEmergencyStopped",
    "isConnected",
    "disconnect",
)
IO_METHODS = ("setStandardDigitalOut", "disconnect")
ABORTED_DIR = ".aborted"
#: UR safety modes (RTDE ``safety_mode``): only NORMAL (1) lets a run start.
SAFETY_NORMAL = 1


class HardwareInputError(ValueError):
    """A run refused before any motion (limits, start pose, speed slider, safety); names it."""


class RunAborted(Exception):
    """A run ended during motion. ``kind``: ``protective_stop``, ``emergency_stop``,
    ``connection_lost``, ``speed_scaling``, ``pressure_sensor``, ``servo_rejected``;
    ``log_dir``: the aborted log (or None if nothing was recorded)."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind
        self.log_dir: Path | None = None


class GraspRefused(RuntimeError):
    """The vacuum did not become steady (no block, a bad seal): the operator re-places it."""


@dataclass(frozen=True)
class URInterfaces:
    """The three ur_rtde interfaces (or objects with the same methods)."""

    control: Any
    receive: Any
    io: Any

    def disconnect(self) -> None:
        for iface in (self.control, self.receive, self.io):
            try:
                iface.disconnect()
            except RuntimeError as exc:  # a lost link: nothing left to close
                log.warning("disconnect failed: %s", exc)


#: ``factory(robot_ip, controller_hz) -> URInterfaces``
InterfaceFactory = Callable[[str, int], URInterfaces]


def connect_ur_rtde(robot_ip: str, controller_hz: int) -> URInterfaces:
    """The real ur_rtde interfaces of the robot at ``robot_ip`` (the ``ur`` extra); the control
    interface uploads its script and takes control of the arm."""
    if not robot_ip:
        raise HardwareInputError("no robot IP: give --robot-ip or set hardware.robot_ip")
    import rtde_control
    import rtde_io
    import rtde_receive

    receive = rtde_receive.RTDEReceiveInterface(robot_ip, float(controller_hz))
    control = rtde_control.RTDEControlInterface(robot_ip, float(controller_hz))
    io = rtde_io.RTDEIOInterface(robot_ip)
    return URInterfaces(control, receive, io)


@dataclass
class Recording:
    """Joint samples (controller clock) and pressure readings (backend clock) of one run."""

    joint_t: list[float] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    qd: list[np.ndarray] = field(default_factory=list)
    host_t: list[float] = field(default_factory=list)  # backend clock at each joint sample
    pressure: list[tuple[float, float]] = field(default_factory=list)
    t_motion_start_s: float | None = None
    t_motion_end_s: float | None = None

    def clock_offset(self) -> float:
        """Controller time − backend time (median over the joint samples)."""
        return float(np.median(np.asarray(self.joint_t) - np.asarray(self.host_t)))

    def pressure_on_log_clock(self) -> tuple[np.ndarray, np.ndarray]:
        """(t (K,), p_kpa (K,)) on the controller clock, strictly increasing (a reading stamped
        no later than its predecessor, two lines read in one go, is dropped)."""
        if not self.pressure:
            return np.empty(0), np.empty(0)
        arr = np.asarray(self.pressure, dtype=float)
        t = arr[:, 0] + self.clock_offset()
        keep = np.concatenate(([True], np.diff(t) > 0))
        return t[keep], arr[keep, 1]

    def recent_pressure(self, window_s: float) -> np.ndarray:
        """Readings (kPa) of the last ``window_s`` of the backend clock."""
        if not self.pressure:
            return np.empty(0)
        arr = np.asarray(self.pressure, dtype=float)
        return arr[arr[:, 0] >= arr[-1, 0] - window_s, 1]


@dataclass(frozen=True)
class MotionPlan:
    """What would be sent: the setpoints at the controller period and the checks' findings."""

    setpoints: Setpoints
    start_error_rad: float
    move_to_start: bool
    payload_kg: float
    payload_cog_m: tuple[float, float, float]

    def describe(self) -> dict[str, Any]:
        sp = self.setpoints
        return {
            "setpoints": int(sp.q.shape[0]),
            "period_s": sp.period_s,
            "motion_time_s": round(sp.duration_s, 4),
            "first_q": [round(float(v), 6) for v in sp.q[0]],
            "last_q": [round(float(v), 6) for v in sp.q[-1]],
            "peak_qd_rad_s": [round(float(v), 4) for v in np.abs(sp.qd).max(axis=0)],
            "peak_qdd_rad_s2": [round(float(v), 4) for v in np.abs(sp.qdd).max(axis=0)],
            "start_error_rad": round(self.start_error_rad, 6),
            "move_to_start": self.move_to_start,
            "payload_kg": round(self.payload_kg, 4),
            "payload_cog_m": [round(v, 5) for v in self.payload_cog_m],
        }


def check_setpoint_limits(sp: Setpoints, robot: RobotModel, tolerance: float) -> None:
    """Raise :class:`HardwareInputError` naming the setpoint and joint if the resampled
    setpoints leave the joint position limits or exceed the speed or acceleration limits
    (by more than ``tolerance`` as a fraction of the limit)."""
    checks = (
        ("q", sp.q, None),
        ("qd", np.abs(sp.qd), robot.qd_max * (1.0 + tolerance)),
        ("qdd", np.abs(sp.qdd), robot.qdd_max * (1.0 + tolerance)),
    )
    for name, values, limit in checks:
        if limit is None:
            bad = np.argwhere((values < robot.q_min - 1e-6) | (values > robot.q_max + 1e-6))
            bound = "position limits"
        else:
            bad = np.argwhere(values > limit)
            bound = "limit"
        if len(bad):
            k, j = (int(v) for v in bad[0])
            ref = (
                f"[{robot.q_min[j]:.4f}, {robot.q_max[j]:.4f}]"
                if limit is None
                else f"{limit[j]:.4f}"
            )
            raise HardwareInputError(
                f"resampled setpoint {k} (t = {k * sp.period_s:.3f} s) joint {j}: '{name}' = "
                f"{values[k, j]:.4f} outside the {bound} {ref}"
            )


class URCell:
    """One UR arm with the vacuum gripper and the pressure sensor.

    Args:
        settings: the ``hardware`` group.
        robot: the arm + gripper model (limits, tool frame, the gripper's payload position).
        interfaces: the control/receive/IO interfaces (:func:`connect_ur_rtde` or simulated).
        pressure: the pressure source (its clock must be ``clock``).
        clock: the backend's clock (s), used to align the pressure readings.
        detector: the suction-loss rule (``label.detector``), applied to the logged pressure.
        operator: shows a message and waits for the operator (re-place a block).
        block_family: (footprint (x, y) m, density kg/m³) of the blocks (``conf/object``): the
            block's centre of gravity for the payload.
    """

    def __init__(
        self,
        settings: URSettings,
        robot: RobotModel,
        interfaces: URInterfaces,
        pressure: PressureSource,
        clock: Callable[[], float],
        detector: Any,
        operator: Callable[[str], Any] = input,
        block_family: tuple[tuple[float, float], float] = ((0.100, 0.100), 7850.0),
    ) -> None:
        self.settings = settings
        self.block_family = block_family
        self.robot = robot
        self.control, self.receive, self.io = interfaces.control, interfaces.receive, interfaces.io
        self.interfaces = interfaces
        self.pressure = pressure
        self.clock = clock
        self.detector = detector
        self.operator = operator
        self.period_s = settings.period_s

    # -- checks before motion ---------------------------------------------------------------
    def payload(self, mass_kg: float) -> tuple[float, tuple[float, float, float]]:
        """(kg, centre of gravity in the flange frame, m) of the gripper plus the block."""
        from gompst.robot.model import BlockSpec

        grip = self.settings.payload
        tool_in_flange = self._tool_offset_m()
        footprint, density = self.block_family
        block = BlockSpec.steel(mass_kg, footprint, density)
        block_cog = tool_in_flange + np.asarray(block.centre_in_tool)
        total = grip.gripper_mass_kg + mass_kg
        cog = (grip.gripper_mass_kg * np.asarray(grip.gripper_cog_m) + mass_kg * block_cog) / total
        return float(total), (float(cog[0]), float(cog[1]), float(cog[2]))

    def _tool_offset_m(self) -> np.ndarray:
        """The tool frame's origin in the flange (tool0) frame (z along the flange axis)."""
        import pinocchio as pin

        model = self.robot.model
        flange = model.getFrameId("tool0")
        data = self.robot.new_data()
        pin.framesForwardKinematics(model, data, self.robot.home_q)
        rel = data.oMf[flange].actInv(data.oMf[self.robot.tool_frame_id])
        return np.asarray(rel.translation, dtype=float)

    def check_robot_state(self, when: str) -> None:
        """Raise :class:`HardwareInputError` unless connected, in normal safety mode and at 100 %
        speed; ``when`` says which check (in the message)."""
        try:
            connected = self.receive.isConnected() and self.control.isConnected()
            mode = int(self.receive.getSafetyMode())
            scaling = float(self.receive.getSpeedScaling())
        except RuntimeError as exc:
            raise HardwareInputError(f"{when}: the robot does not answer ({exc})") from None
        if not connected:
            raise HardwareInputError(f"{when}: not connected to the robot")
        if mode != SAFETY_NORMAL:
            raise HardwareInputError(
                f"{when}: safety mode {mode} is not NORMAL ({SAFETY_NORMAL}): clear the stop first"
            )
        self._check_scaling(scaling, when, HardwareInputError)

    def _check_scaling(self, scaling: float, when: str, error: type) -> None:
        if abs(scaling - 1.0) > self.settings.speed_scaling_tolerance:
            message = (
                f"{when}: speed slider at {scaling * 100:.1f} %, not 100 %: a time-optimal plan "
                "must not be slowed silently; set the slider to 100 % and run again"
            )
            if error is RunAborted:
                raise RunAborted("speed_scaling", message)
            raise error(message)

    def prepare(
        self, sp: Setpoints, mass_kg: float, move_to_start: bool, dry_run: bool
    ) -> MotionPlan:
        """Every check before motion (module docstring); then (not ``dry_run``) the moveJ to
        the start if allowed and needed, and the payload. Raises :class:`HardwareInputError`."""
        if abs(sp.period_s - self.period_s) > 1e-12:
            raise HardwareInputError(
                f"setpoints at {sp.period_s} s, the controller runs at {self.period_s} s"
            )
        check_setpoint_limits(sp, self.robot, self.settings.limit_tolerance)
        self.check_robot_state("before motion")
        actual = np.asarray(self.receive.getActualQ(), dtype=float)
        error = float(np.max(np.abs(actual - sp.q[0])))
        if error > self.settings.start_tolerance_rad and not move_to_start:
            j = int(np.argmax(np.abs(actual - sp.q[0])))
            raise HardwareInputError(
                f"the robot is {error:.4f} rad from the trajectory's start (joint {j}: actual "
                f"{actual[j]:.4f}, start {sp.q[0, j]:.4f}; tolerance "
                f"{self.settings.start_tolerance_rad} rad): move it there or pass --move-to-start"
            )
        mass, cog = self.payload(mass_kg)
        plan = MotionPlan(
            sp, error, move_to_start and error > self.settings.start_tolerance_rad, mass, cog
        )
        if dry_run:
            return plan
        if plan.move_to_start:
            mts = self.settings.move_to_start
            if not self.control.moveJ(
                list(map(float, sp.q[0])), mts.speed_rad_s, mts.acceleration_rad_s2, False
            ):
                raise HardwareInputError("moveJ to the trajectory's start was rejected")
            actual = np.asarray(self.receive.getActualQ(), dtype=float)
            if np.max(np.abs(actual - sp.q[0])) > self.settings.start_tolerance_rad:
                raise HardwareInputError("after moveJ the robot is still not at the start")
        if not self.control.setPayload(mass, list(cog)):
            raise HardwareInputError(f"setPayload({mass:.3f} kg, {list(cog)}) was rejected")
        return plan

    # -- streaming --------------------------------------------------------------------------
    def _check_during(self) -> None:
        try:
            if not (self.receive.isConnected() and self.control.isConnected()):
                raise RunAborted("connection_lost", "connection to the robot lost during motion")
            if self.receive.isEmergencyStopped():
                raise RunAborted("emergency_stop", "emergency stop during motion")
            if self.receive.isProtectiveStopped():
                raise RunAborted("protective_stop", "protective stop during motion")
            scaling = float(self.receive.getSpeedScaling())
        except RuntimeError as exc:
            raise RunAborted("connection_lost", f"the robot stopped answering: {exc}") from None
        self._check_scaling(scaling, "during motion", RunAborted)

    def _tick(self, q_target: np.ndarray, rec: Recording | None) -> None:
        servo = self.settings.servo
        try:
            t_start = self.control.initPeriod()
            self._check_during()
            accepted = self.control.servoJ(
                [float(v) for v in q_target],
                servo.speed_rad_s,
                servo.acceleration_rad_s2,
                self.period_s,
                servo.lookahead_s,
                servo.gain,
            )
            self.control.waitPeriod(t_start)
            if not accepted:
                raise RunAborted("servo_rejected", "servoJ rejected by the controller")
            t = float(self.receive.getTimestamp())
            q = np.asarray(self.receive.getActualQ(), dtype=float)
            qd = np.asarray(self.receive.getActualQd(), dtype=float)
        except RuntimeError as exc:
            if isinstance(exc, RunAborted):
                raise
            raise RunAborted("connection_lost", f"the robot stopped answering: {exc}") from None
        try:
            readings = self.pressure.poll()
        except PressureSourceError as exc:
            raise RunAborted("pressure_sensor", str(exc)) from None
        if rec is not None:
            rec.joint_t.append(t)
            rec.q.append(q)
            rec.qd.append(qd)
            rec.host_t.append(self.clock())
            rec.pressure.extend(readings)

    def stream(self, q_targets: np.ndarray, rec: Recording | None) -> None:
        """One servoJ target per period (``q_targets`` (K, 6) rad)."""
        for q in q_targets:
            self._tick(q, rec)

    def hold(self, q: np.ndarray, duration_s: float, rec: Recording | None) -> None:
        """Servo at ``q`` for ``duration_s`` (the servo keeps running, samples recorded)."""
        n = max(round(duration_s / self.period_s), 1)
        self.stream(np.repeat(np.asarray(q, dtype=float)[None, :], n, axis=0), rec)

    def grasp(self, q: np.ndarray, rec: Recording) -> None:
        """Vacuum on and servo at ``q`` until the vacuum is steady (``hardware.vacuum``); raises
        :class:`GraspRefused` after ``vacuum.timeout_s``. The readings of the wait are kept
        (only the last steady window: the log's pre-motion baseline)."""
        vac = self.settings.vacuum
        if not self.io.setStandardDigitalOut(vac.digital_output, True):
            raise HardwareInputError(f"digital output {vac.digital_output}: vacuum on rejected")
        p_atm = self.detector.p_atm_kpa
        n_max = int(np.ceil(vac.timeout_s / self.period_s))
        window = int(np.ceil(vac.steady_window_s / self.period_s))
        for k in range(n_max):
            self._tick(q, rec)
            if k < window:
                continue
            recent = rec.recent_pressure(vac.steady_window_s)
            if (
                recent.size >= 3
                and np.ptp(recent) < vac.steady_tolerance_kpa
                and p_atm - recent.max() >= vac.min_vacuum_kpa
            ):
                return
        self.vacuum_off()
        raise GraspRefused(
            f"no steady vacuum within {vac.timeout_s} s (at least {vac.min_vacuum_kpa} kPa below "
            f"ambient, spread < {vac.steady_tolerance_kpa} kPa): is the block under the cups?"
        )

    def vacuum_off(self) -> None:
        self.io.setStandardDigitalOut(self.settings.vacuum.digital_output, False)

    def stop_servo(self) -> None:
        """End servo mode (``servoStop``); errors of a lost link are logged."""
        try:
            self.control.servoStop()
        except RuntimeError as exc:
            log.warning("servoStop failed: %s", exc)

    def abort(self, exc: RunAborted) -> None:
        """End a run cleanly after ``exc``: servoStop, stopScript (the vacuum stays on)."""
        log.error("run aborted (%s): %s", exc.kind, exc)
        self.stop_servo()
        try:
            self.control.stopScript()
        except RuntimeError as err:
            log.warning("stopScript failed: %s", err)

    # -- one recorded motion ------------------------------------------------------------------
    def run_motion(
        self,
        sp: Setpoints,
        hold_s: float,
        write_log: Callable[[Recording, dict[str, Any], Path], Path],
        log_dir: Path | None,
        lift_id: str,
    ) -> tuple[Recording, Path | None]:
        """Grasp at the start, ``pre_motion_s`` at rest, the setpoints, ``hold_s`` at the end,
        all recorded; then servoStop. ``write_log(rec, extra, parent)`` writes the raw log;
        on :class:`RunAborted` the aborted log goes to ``log_dir/.aborted`` and it re-raises."""
        rec = Recording()
        self.pressure.start()
        try:
            self.grasp(sp.q[0], rec)
            # the log starts with the steady vacuum: drop the samples of the wait before it
            self._trim_to_window(rec, self.settings.vacuum.steady_window_s)
            self.hold(sp.q[0], self.settings.pre_motion_s, rec)
            rec.t_motion_start_s = self._next_timestamp(rec)
            self.stream(sp.q[1:], rec)
            rec.t_motion_end_s = rec.joint_t[-1]
            self.hold(sp.q[-1], hold_s, rec)
        except RunAborted as exc:
            self.abort(exc)
            self.pressure.close()
            if log_dir is not None and rec.joint_t:
                exc.log_dir = write_aborted_log(self, rec, exc, log_dir / ABORTED_DIR, lift_id)
            raise
        self.stop_servo()
        self.pressure.close()
        out = None if log_dir is None else write_log(rec, {}, log_dir)
        return rec, out

    def _next_timestamp(self, rec: Recording) -> float:
        return rec.joint_t[-1] + self.period_s

    @staticmethod
    def _trim_to_window(rec: Recording, window_s: float) -> None:
        if not rec.joint_t:
            return
        t_end = rec.host_t[-1]
        k = int(np.searchsorted(np.asarray(rec.host_t), t_end - window_s))
        for name in ("joint_t", "q", "qd", "host_t"):
            setattr(rec, name, getattr(rec, name)[k:])
        rec.pressure = [r for r in rec.pressure if r[0] >= rec.host_t[0] - 0.01]

    def judge(self, rec: Recording) -> dict[str, Any]:
        """The suction-loss rule on the logged pressure (motion-start clock)."""
        t, p = rec.pressure_on_log_clock()
        d = self.detector.detect(t - rec.t_motion_start_s, p)
        t_loss = None if d.t_loss_s is None or not np.isfinite(d.t_loss_s) else float(d.t_loss_s)
        return {"failed": bool(d.failed), "status": d.status, "t_loss_s": t_loss}

    def raw_log_tables(self, rec: Recording) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """(joints, pressure) columns of the raw-log format from a recording."""
        q = np.asarray(rec.q)
        qd = np.asarray(rec.qd)
        joints: dict[str, np.ndarray] = {"timestamp": np.asarray(rec.joint_t)}
        for j in range(6):
            joints[f"actual_q_{j}"] = q[:, j]
        for j in range(6):
            joints[f"actual_qd_{j}"] = qd[:, j]
        tp, pk = rec.pressure_on_log_clock()
        return joints, {"timestamp": tp, "p_kpa": pk}


def write_aborted_log(
    cell: URCell, rec: Recording, exc: RunAborted, parent: Path, lift_id: str
) -> Path:
    """The recording of an aborted run as a complete raw-log folder ``parent/lift_id`` (meta,
    joints, pressure; written atomically), ``extra.aborted`` = ``exc.kind``."""
    import json

    import pandas as pd

    from gompst.io import atomic_directory

    joints, pressure = cell.raw_log_tables(rec)
    meta = {
        "schema_version": 1,
        "source": "hardware",
        "lift_id": lift_id,
        "started_at": now_iso(),
        "seed": None,
        "t_motion_start_s": rec.t_motion_start_s,
        "extra": {
            "aborted": exc.kind,
            "abort_message": str(exc),
            "t_abort_s": rec.joint_t[-1],
            "controller_hz": cell.settings.controller_hz,
        },
    }
    out = Path(parent) / lift_id
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_directory(out) as tmp:
        (tmp / "meta.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
        pd.DataFrame(joints).to_csv(tmp / "joints.csv", index=False, float_format="%.6f")
        pd.DataFrame(pressure).to_csv(tmp / "pressure.csv", index=False, float_format="%.6f")
    return out


def now_iso() -> str:
    """The wall clock (UTC, ISO 8601) for ``meta.started_at``."""
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def monotonic() -> float:
    return time.monotonic()
