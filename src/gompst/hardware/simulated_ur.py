"""A simulated UR: ur_rtde's control, receive and IO interfaces over the virtual cell's physics.

:class:`SimulatedUR` is one arm on a virtual clock; :meth:`SimulatedUR.interfaces` hands out
objects with the method names and signatures of ``rtde_control.RTDEControlInterface``,
``rtde_receive.RTDEReceiveInterface`` and ``rtde_io.RTDEIOInterface`` that the backend
(:mod:`gompst.hardware.ur`, :data:`~gompst.hardware.ur.CONTROL_METHODS`) calls, and
:meth:`SimulatedUR.pressure_source` the gripper's sensor. ``waitPeriod`` advances the clock one
controller period; with the vacuum on, the cell's physics (:class:`gompst.cell.simulate.CellRun`,
the loop the virtual cell itself runs) steps through it, tracking the servo reference.

Model, and what it leaves out:

* **servoJ**: one target per period; the reference moves linearly from the previous target to
  the newest over the next period, ``command_delay_periods`` late (the cell's servo model), with
  the velocity and acceleration feedforward from the differences of the targets (servoJ carries
  no velocity). ``lookahead_time`` and ``gain`` are range-checked as ur_rtde does, not modelled.
* **vacuum** (the configured digital output): switching it on places the block in the gripper
  at the settled grasp (the cell's start state: the block is under the cups, vacuum steady) at
  the current joints, which must be at rest; off releases it (the physics run ends). Without a
  block the arm follows the reference exactly (kinematic) and the sensor reads ambient.
* **moveJ**: a joint-space trapezoid at the given speed and acceleration, blocking.
* **faults** (:meth:`SimulatedUR.inject`, at a virtual time): ``protective_stop``,
  ``emergency_stop`` (the arm halts, servoJ returns False, the safety mode changes),
  ``disconnect`` (every call raises ``RuntimeError`` as ur_rtde does on a dead socket),
  ``speed_scaling`` (the slider's value) and ``sensor_stall`` (the sensor goes silent).
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gompst.cell.params import TrialPhysics
from gompst.cell.scene import CellScene
from gompst.cell.simulate import CellRun
from gompst.hardware.pressure import PressureSourceError
from gompst.hardware.settings import GAIN_RANGE, LOOKAHEAD_RANGE_S
from gompst.hardware.ur import URInterfaces

SAFETY_MODES = {"normal": 1, "protective_stop": 3, "emergency_stop": 7}
FAULTS = ("protective_stop", "emergency_stop", "disconnect", "speed_scaling", "sensor_stall")
P_ATM_KPA = 101.325


@dataclass
class _Fault:
    at_s: float
    kind: str
    value: float | None = None


@dataclass
class _Calls:
    """What the interfaces were asked (tests read it)."""

    servoj: int = 0
    movej: list[list[float]] = field(default_factory=list)
    payloads: list[tuple[float, list[float]]] = field(default_factory=list)
    digital_out: list[tuple[int, bool]] = field(default_factory=list)
    servo_stops: int = 0
    script_stops: int = 0


class SimulatedUR:
    """One simulated arm with its cell.

    Args:
        scene: the cell scene holding the block to grasp (``LiftRunner.scene(mass)`` or
            ``Executor.scene(mass)``).
        physics: the trial physics (``CellParams.nominal()`` or a drawn trial).
        q0: (6,) rad, the arm's joints at start.
        rng: the sensor noise generator.
        period_s: the controller period (1/125 or 1/500 s).
        vacuum_output: the standard digital output of the ejector.
    """

    def __init__(
        self,
        scene: CellScene,
        physics: TrialPhysics,
        q0: np.ndarray,
        rng: np.random.Generator,
        period_s: float,
        vacuum_output: int,
    ) -> None:
        self.scene, self.physics, self.rng = scene, physics, rng
        self.period_s = float(period_s)
        self.vacuum_output = int(vacuum_output)
        self.time_s = 0.0
        self._q = np.asarray(q0, dtype=float).copy()
        self._qd = np.zeros(6)
        self._targets: list[np.ndarray] = []  # the newest servoJ targets, one per period
        self._target_t: list[float] = []
        self._run: CellRun | None = None
        self._run_t0 = 0.0
        self._sensor_seen = 0
        self._ambient_next = 0.0
        self.connected = True
        self.script_running = True
        self.safety = "normal"
        self.speed_scaling = 1.0
        self.sensor_stalled = False
        self._faults: list[_Fault] = []
        self.calls = _Calls()
        self.payload: tuple[float, list[float]] | None = None
        self._sensor_period = 1.0 / physics.sensor_rate_hz

    # -- faults ----------------------------------------------------------------------------
    def inject(self, at_s: float, kind: str, value: float | None = None) -> None:
        """Schedule a fault at virtual time ``at_s`` (one of :data:`FAULTS`)."""
        if kind not in FAULTS:
            raise ValueError(f"unknown fault {kind!r}; known: {list(FAULTS)}")
        self._faults.append(_Fault(float(at_s), kind, value))

    def _apply_faults(self) -> None:
        for fault in [f for f in self._faults if f.at_s <= self.time_s]:
            self._faults.remove(fault)
            if fault.kind in ("protective_stop", "emergency_stop"):
                self.safety = fault.kind
                self._targets, self._target_t = [self._q.copy()], [self.time_s]
            elif fault.kind == "disconnect":
                self.connected = False
            elif fault.kind == "speed_scaling":
                self.speed_scaling = float(fault.value)
            else:
                self.sensor_stalled = True

    def require_link(self) -> None:
        if not self.connected:
            raise RuntimeError("simulated UR: the RTDE connection is lost")

    # -- state -----------------------------------------------------------------------------
    @property
    def holding_block(self) -> bool:
        return self._run is not None

    @property
    def q(self) -> np.ndarray:
        return self._q.copy() if self._run is None else self._run.q

    @property
    def qd(self) -> np.ndarray:
        return self._qd.copy() if self._run is None else self._run.qd

    @property
    def cell_run(self) -> CellRun | None:
        """The physics run of the grasped block (None without vacuum)."""
        return self._run

    # -- motion ----------------------------------------------------------------------------
    def servo_target(self, q: np.ndarray) -> bool:
        if self.safety != "normal" or not self.script_running:
            return False
        self._targets.append(np.asarray(q, dtype=float).copy())
        self._target_t.append(self.time_s)
        del self._targets[:-3], self._target_t[:-3]
        return True

    def _reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Servo reference at ``t`` (see the module docstring)."""
        targets = self._targets
        if not targets:
            q = self._q if self._run is None else self._run.q
            return q, np.zeros(6), np.zeros(6)
        delay = self.physics.command_delay_periods * self.period_s
        newest = targets[-1]
        if len(targets) == 1:
            return newest, np.zeros(6), np.zeros(6)
        prev = targets[-2]
        start = self._target_t[-1] + delay - self.period_s
        a = min(max((t - start) / self.period_s, 0.0), 1.0)
        slope = (newest - prev) / self.period_s
        q_r = prev + a * (newest - prev)
        acc = np.zeros(6)
        if len(targets) == 3:
            acc = (slope - (prev - targets[-3]) / self.period_s) / self.period_s
        if a >= 1.0:
            return q_r, np.zeros(6), np.zeros(6)
        return q_r, slope, acc

    def advance(self, duration_s: float) -> None:
        """Advance the virtual clock (and the physics with a block held) by ``duration_s``."""
        end = self.time_s + duration_s
        if self._run is None:
            q_r, qd_r, _ = self._reference(end)
            self._q, self._qd = np.asarray(q_r, dtype=float).copy(), np.asarray(qd_r).copy()
            self.time_s = end
        else:
            run = self._run
            while self._run_t0 + run.t < end - 1e-12:
                t = self._run_t0 + run.t
                run.step(*self._reference(t))
            self.time_s = end
        self._apply_faults()
        if self._run is not None and self.safety != "normal":
            self._targets, self._target_t = [self._run.q], [self.time_s]

    def move_joints(self, q: np.ndarray, speed: float, acceleration: float) -> bool:
        """Blocking joint-space trapezoid to ``q`` (moveJ)."""
        if self.safety != "normal":
            return False
        start = self.q
        delta = np.asarray(q, dtype=float) - start
        dist = float(np.abs(delta).max())
        if dist == 0.0:
            return True
        t_acc = speed / acceleration
        if dist < speed * t_acc:  # triangular profile
            t_acc = math.sqrt(dist / acceleration)
            v = acceleration * t_acc
            total = 2 * t_acc
        else:
            v = speed
            total = dist / speed + t_acc
        n = math.ceil(total / self.period_s)
        for k in range(1, n + 1):
            t = min(k * self.period_s, total)
            if t < t_acc:
                s = 0.5 * acceleration * t * t
            elif t > total - t_acc:
                s = dist - 0.5 * acceleration * (total - t) ** 2
            else:
                s = 0.5 * acceleration * t_acc**2 + v * (t - t_acc)
            self.servo_target(start + delta * (s / dist))
            self.advance(self.period_s)
        return True

    def set_vacuum(self, on: bool) -> None:
        if on and self._run is None:
            q = self.q
            self._run = CellRun(self.scene, self.physics, q, self.rng)
            self._run_t0 = self.time_s
            self._sensor_seen = 0
        elif not on and self._run is not None:
            self._q, self._qd = self._run.q, np.zeros(6)
            self._run = None
            self._ambient_next = self.time_s

    # -- sensor ----------------------------------------------------------------------------
    def sensor_readings(self) -> list[tuple[float, float]]:
        """New readings (virtual time s, kPa absolute) since the last call."""
        if self.sensor_stalled:
            return []
        out: list[tuple[float, float]] = []
        if self._run is not None:
            times, values = self._run.sensor.times, self._run.sensor.values
            for k in range(self._sensor_seen, len(times)):
                out.append((self._run_t0 + times[k], values[k] / 1e3))
            self._sensor_seen = len(times)
        else:
            while self._ambient_next <= self.time_s:
                out.append((self._ambient_next, P_ATM_KPA))
                self._ambient_next += self._sensor_period
        return out

    # -- interfaces ------------------------------------------------------------------------
    def interfaces(self) -> URInterfaces:
        return URInterfaces(SimulatedControl(self), SimulatedReceive(self), SimulatedIO(self))

    def pressure_source(self, timeout_s: float) -> SimulatedPressure:
        return SimulatedPressure(self, timeout_s)

    def clock(self) -> float:
        return self.time_s


class SimulatedControl:
    """``rtde_control.RTDEControlInterface``'s methods the backend uses."""

    def __init__(self, ur: SimulatedUR) -> None:
        self.ur = ur

    def initPeriod(self) -> dt.timedelta:
        self.ur.require_link()
        return dt.timedelta(seconds=self.ur.time_s)

    def waitPeriod(self, t_cycle_start: dt.timedelta) -> None:
        ur = self.ur
        end = t_cycle_start.total_seconds() + ur.period_s
        if end > ur.time_s:
            ur.advance(end - ur.time_s)

    def servoJ(
        self,
        q: list[float],
        speed: float,
        acceleration: float,
        time: float,
        lookahead_time: float,
        gain: float,
    ) -> bool:
        self.ur.require_link()
        if len(q) != 6 or not all(math.isfinite(v) for v in q):
            raise ValueError("servoJ: q must be 6 finite joint positions")
        lo, hi = LOOKAHEAD_RANGE_S
        if not lo <= lookahead_time <= hi:
            raise ValueError(f"servoJ: lookahead_time must be in [{lo}, {hi}]")
        lo, hi = GAIN_RANGE
        if not lo <= gain <= hi:
            raise ValueError(f"servoJ: gain must be in [{lo}, {hi}]")
        if time <= 0 or speed <= 0 or acceleration <= 0:
            raise ValueError("servoJ: speed, acceleration and time must be > 0")
        self.ur.calls.servoj += 1
        return self.ur.servo_target(np.asarray(q, dtype=float))

    def servoStop(self, a: float = 10.0) -> bool:
        self.ur.require_link()
        self.ur.calls.servo_stops += 1
        self.ur._targets, self.ur._target_t = [self.ur.q], [self.ur.time_s]
        return True

    def stopScript(self) -> None:
        self.ur.require_link()
        self.ur.calls.script_stops += 1
        self.ur.script_running = False

    def moveJ(
        self,
        q: list[float],
        speed: float = 1.05,
        acceleration: float = 1.4,
        asynchronous: bool = False,
    ) -> bool:
        self.ur.require_link()
        self.ur.calls.movej.append(list(q))
        return self.ur.move_joints(np.asarray(q, dtype=float), speed, acceleration)

    def setPayload(self, mass: float, cog: list[float]) -> bool:
        self.ur.require_link()
        self.ur.calls.payloads.append((float(mass), list(cog)))
        self.ur.payload = (float(mass), list(cog))
        return True

    def isConnected(self) -> bool:
        return self.ur.connected

    def isProgramRunning(self) -> bool:
        return self.ur.script_running

    def disconnect(self) -> None:
        self.ur.connected = False


class SimulatedReceive:
    """``rtde_receive.RTDEReceiveInterface``'s methods the backend uses."""

    def __init__(self, ur: SimulatedUR) -> None:
        self.ur = ur

    def getActualQ(self) -> list[float]:
        self.ur.require_link()
        return [float(v) for v in self.ur.q]

    def getActualQd(self) -> list[float]:
        self.ur.require_link()
        return [float(v) for v in self.ur.qd]

    def getTimestamp(self) -> float:
        self.ur.require_link()
        return float(self.ur.time_s)

    def getSpeedScaling(self) -> float:
        self.ur.require_link()
        return float(self.ur.speed_scaling)

    def getSafetyMode(self) -> int:
        self.ur.require_link()
        return SAFETY_MODES[self.ur.safety]

    def isProtectiveStopped(self) -> bool:
        self.ur.require_link()
        return self.ur.safety == "protective_stop"

    def isEmergencyStopped(self) -> bool:
        self.ur.require_link()
        return self.ur.safety == "emergency_stop"

    def isConnected(self) -> bool:
        return self.ur.connected

    def disconnect(self) -> None:
        self.ur.connected = False


class SimulatedIO:
    """``rtde_io.RTDEIOInterface``'s methods the backend uses."""

    def __init__(self, ur: SimulatedUR) -> None:
        self.ur = ur

    def setStandardDigitalOut(self, output_id: int, signal_level: bool) -> bool:
        self.ur.require_link()
        self.ur.calls.digital_out.append((int(output_id), bool(signal_level)))
        if int(output_id) == self.ur.vacuum_output:
            self.ur.set_vacuum(bool(signal_level))
        return True

    def disconnect(self) -> None:
        self.ur.connected = False


class SimulatedPressure:
    """The gripper's sensor of a :class:`SimulatedUR` as a pressure source (virtual clock)."""

    def __init__(self, ur: SimulatedUR, timeout_s: float) -> None:
        self.ur, self.timeout_s = ur, float(timeout_s)
        self._last = 0.0

    def start(self) -> None:
        self._last = self.ur.time_s

    def poll(self) -> list[tuple[float, float]]:
        out = self.ur.sensor_readings()
        if out:
            self._last = self.ur.time_s
        elif self.ur.time_s - self._last > self.timeout_s:
            raise PressureSourceError(
                f"simulated pressure sensor: no reading for {self.ur.time_s - self._last:.2f} s "
                f"(timeout {self.timeout_s} s): the sensor is stalled or disconnected"
            )
        return out

    def close(self) -> None:
        return None


__all__: list[Any] = ["SimulatedUR"]
