"""One run of the cell: settle with the block grasped, follow 125 Hz joint setpoints, record.

The arm is driven as a UR joint servo: setpoints arrive every ``command_period_s``; the servo
interpolates linearly towards the newest one (so it lags by ``command_delay_periods``) and a
computed-torque inner loop (MuJoCo's own mass matrix and bias forces of the arm, refreshed at
125 Hz, plus the gravity of the configured payload — the block's mass at its centre, as set on a
UR's payload screen; the block's inertial load is a disturbance) tracks it at the physics rate.
Torques are clipped to the UR5's effort limits and every clipped step is counted.

**Truth.** The true separation ``t_separation_s`` is the instant the grasp is lost: the start
of the interval, ending in the drop, in which no cup holds (a cup holds while its lip is on the
block face, compression > 0, and it keeps ``HOLD_FRACTION`` of its static vacuum). The drop is
confirmed (``t_drop_s``, the run counts as failed) when the block has moved ``separation_m``
from its grasp pose in the gripper; if a cup still held then (a block dragged off by sliding),
the separation is the drop itself.

The suction model (:mod:`gompst.cell.suction`) is evaluated between ``mj_step1`` and
``mj_step2`` every physics step and its forces applied through ``xfrc_applied`` to the block and,
opposite, to the gripper body.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from gompst.cell.params import TrialPhysics
from gompst.cell.scene import CellScene
from gompst.cell.sensor import PressureSensor
from gompst.cell.suction import SuctionModel, SuctionState


@dataclass(frozen=True)
class Setpoints:
    """Joint setpoints at the command period: ``q, qd, qdd`` each (K, 6) rad, rad/s, rad/s²."""

    period_s: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    def __post_init__(self) -> None:
        k = self.q.shape[0]
        for name in ("q", "qd", "qdd"):
            arr = getattr(self, name)
            if arr.shape != (k, 6) or k < 1:
                raise ValueError(f"setpoints '{name}' must be (K, 6) like q, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"setpoints '{name}' contain NaN or inf")

    @property
    def duration_s(self) -> float:
        return (self.q.shape[0] - 1) * self.period_s


@dataclass
class RunRecord:
    """What one run produced. Times s from the start of the run (settling included)."""

    joint_t: np.ndarray  # (N,) 125 Hz
    joint_q: np.ndarray  # (N, 6) actual positions
    joint_qd: np.ndarray  # (N, 6) actual velocities
    joint_qdd: np.ndarray  # (N, 6) true accelerations (MuJoCo's qacc at the sample)
    pressure_t: np.ndarray  # (K,) sensor clock
    pressure_pa: np.ndarray  # (K,) sensor readings (absolute)
    specific_force_tool: np.ndarray  # (N, 3) true s = R_toolᵀ(a − g) of the tool origin, m/s²
    truth_t: np.ndarray  # (S,) physics-step times of the fine truth below
    manifold_pa: np.ndarray  # (S,) true manifold pressure
    cup_pa: np.ndarray  # (S, 4) true cup pressures
    separation_m: np.ndarray  # (S,) block displacement from its grasp pose (tool frame)
    motion_start_s: float
    motion_end_s: float
    t_separation_s: float | None  # true separation: the grasp is lost (see :func:`simulate`)
    collision: tuple[float, str, str] | None  # (time, robot body, obstacle) of the first contact
    saturated_steps: int
    max_torque_ratio: float  # max |τ_cmd| / τ_max over the run (before clipping)
    tracking_error_rad: float  # max |q_ref − q| during the motion
    extras: dict = field(default_factory=dict)
    t_drop_s: float | None = None  # drop confirmed (block ``separation_m`` from its grasp pose)
    cups_holding: np.ndarray | None = None  # (S,) int, cups whose lip is on the face with vacuum

    @property
    def failed(self) -> bool:
        return self.t_separation_s is not None


# Called every physics step with (t, data, suction state); read-only (see :func:`simulate`).
StepObserver = Callable[[float, mujoco.MjData, SuctionState], None]

HOLD_FRACTION = 0.05  # a cup with less than 5 % of its static vacuum no longer holds


def _steady_pressures(model: SuctionModel) -> tuple[float, float]:
    """Cup and manifold pressure (Pa) of a static hold with base leaks only (bisection)."""
    ph = model.ph
    g = ph.tube_conductance_m3_s_pa
    area = np.full(4, ph.base_leak_m2)

    def residual(p_cup: float) -> tuple[float, float]:
        q_leak = float(model._leak_flow(np.array([p_cup]), area[:1])[0][0])
        p_man = p_cup - q_leak / g
        q_gen = model.gen_slope * max(p_man - model.p_ult, 0.0)
        return 4.0 * q_leak - q_gen, p_man

    lo, hi = model.p_ult, model.p_atm
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if residual(mid)[0] > 0.0:
            lo = mid
        else:
            hi = mid
    p_cup = 0.5 * (lo + hi)
    return p_cup, residual(p_cup)[1]


class CellRun:
    """The cell's physics, one step at a time: the run loop :func:`simulate` drives and the
    simulated UR (:mod:`gompst.hardware.simulated_ur`) steps between its servo commands.

    Built at rest at ``q0`` with the block grasped at equilibrium (time 0). Each :meth:`step`
    advances one physics step (``dt``) tracking the joint reference ``(q_r, qd_r, qdd_r)`` with
    the computed-torque servo of the module docstring; every ``ticks_per_period``-th step (from
    step 0) is a controller tick whose joints and specific force are recorded. :meth:`record`
    returns what was recorded as a :class:`RunRecord`.

    Args:
        scene, physics, rng, external_force, observer: as for :func:`simulate`.
        q0: (6,) rad, the arm's start configuration.
        expected_steps: buffer size hint (the number of steps the caller will take).
    """

    def __init__(
        self,
        scene: CellScene,
        physics: TrialPhysics,
        q0: np.ndarray,
        rng: np.random.Generator,
        external_force: Callable[[float], np.ndarray] | None = None,
        observer: StepObserver | None = None,
        expected_steps: int = 0,
    ) -> None:
        m = scene.model
        self.scene, self.physics = scene, physics
        self.model = m
        self.dt = dt = float(m.opt.timestep)
        d = self.data = mujoco.MjData(m)
        qa = np.array(scene.qpos_ids)
        va = np.array(scene.dof_ids)
        if not (np.all(qa == np.arange(6)) and np.all(va == np.arange(6))):
            raise RuntimeError("arm joints must be the first six qpos/dofs of the scene")
        self.ticks_per_period = round(physics.command_period_s / dt)
        self.external_force, self.observer = external_force, observer

        # ---- initial state: arm at q0 at rest, block grasped at equilibrium -------------------
        d.qpos[:6] = q0
        mujoco.mj_forward(m, d)
        gb, bb = scene.gripper_body, scene.block_body
        self._gb, self._bb = gb, bb
        tool_rot = d.xmat[gb].reshape(3, 3).copy()
        tool_pos = d.xpos[gb].copy()
        suction = self.suction = SuctionModel(physics, scene.cup_positions_tool, scene.cup_area_m2)
        p_cup0, p_man0 = _steady_pressures(suction)
        self.p_cup0, self.p_man0 = p_cup0, p_man0
        mass = scene.block.mass_kg
        g_tool = tool_rot.T @ np.array([0.0, 0.0, -physics.gravity_m_s2])
        f_vac0 = (suction.p_atm - p_cup0) * scene.cup_area_m2
        comp0 = max(f_vac0 - mass * g_tool[2] / 4.0, 0.0) / physics.axial_stiffness_n_m
        half_h = scene.block.size_m[2] / 2.0
        ox, oy = physics.block_offset_m
        cy, sy = math.cos(physics.block_yaw_rad), math.sin(physics.block_yaw_rad)
        yaw = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        # shear pre-deflection of the lips under the block's weight (static equilibrium)
        shear0 = mass * g_tool[:2] / (4.0 * physics.shear_stiffness_n_m)
        centre_tool = np.array([ox, oy, half_h - comp0])
        block_rot = tool_rot @ yaw
        contact_tool = scene.cup_positions_tool + np.array([0.0, 0.0, -comp0])
        contact_block = (contact_tool - centre_tool) @ yaw  # yawᵀ applied row-wise
        centre_tool = centre_tool + np.array([shear0[0], shear0[1], 0.0])  # grasp pose, loaded
        self._centre_tool = centre_tool
        block_pos = tool_pos + tool_rot @ centre_tool
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, block_rot.reshape(9))
        bq = scene.block_qpos
        d.qpos[bq : bq + 3] = block_pos
        d.qpos[bq + 3 : bq + 7] = quat
        mujoco.mj_forward(m, d)
        self.state: SuctionState = suction.initial_state(contact_block, p_cup0, p_man0)
        self.sensor = PressureSensor(physics, rng, p_man0)

        # ---- recording buffers (grown on demand) ----------------------------------------------
        self._n_ticks_cap = max(expected_steps // self.ticks_per_period + 1, 16)
        self._n_steps_cap = max(expected_steps, 16)
        self._jt = np.empty(self._n_ticks_cap)
        self._jq = np.empty((self._n_ticks_cap, 6))
        self._jqd = np.empty((self._n_ticks_cap, 6))
        self._jqdd = np.empty((self._n_ticks_cap, 6))
        self._sf = np.empty((self._n_ticks_cap, 3))
        self._tt = np.empty(self._n_steps_cap)
        self._man = np.empty(self._n_steps_cap)
        self._cupp = np.empty((self._n_steps_cap, 4))
        self._sep = np.empty(self._n_steps_cap)
        self._holding = np.empty(self._n_steps_cap, dtype=np.int8)
        self._acc6 = np.zeros(6)
        self._mfull = np.zeros((m.nv, m.nv))
        self._jacp = np.zeros((3, m.nv))
        self._payload_weight = np.array([0.0, 0.0, mass * physics.gravity_m_s2])  # N, world, up
        self._tau_payload = np.zeros(6)
        self._m_arm = self._mfull[:6, :6]
        self._inv_effort = 1.0 / scene.effort_max
        self.t_separation_s: float | None = None  # grasp lost (start of the no-cup interval)
        self.t_drop_s: float | None = None  # drop confirmed: block moved ``separation_m``
        self._t_lost: float | None = None  # start of the current interval in which no cup holds
        # a cup holds while its lip is on the face and it keeps HOLD_FRACTION of its static vacuum
        self._p_cup_hold = suction.p_atm - HOLD_FRACTION * (suction.p_atm - p_cup0)
        self.collision: tuple[float, str, str] | None = None
        self.saturated_steps = 0
        self.max_torque_ratio = 0.0
        self.tracking_error_rad = 0.0
        self.steps = 0
        self.ticks = 0
        # views into the MuJoCo data: they follow the simulation without re-slicing every step
        self._q, self._qd = d.qpos[:6], d.qvel[:6]
        self._tool_rot, self._tool_pos = d.xmat[gb].reshape(3, 3), d.xpos[gb]
        self._block_rot, self._block_pos = d.xmat[bb].reshape(3, 3), d.xpos[bb]
        self._grip_com = d.xipos[gb]

    @property
    def t(self) -> float:
        """Time of the next step (s since the start of the run)."""
        return self.steps * self.dt

    @property
    def q(self) -> np.ndarray:
        """(6,) actual joint positions (a copy)."""
        return self._q.copy()

    @property
    def qd(self) -> np.ndarray:
        """(6,) actual joint velocities (a copy)."""
        return self._qd.copy()

    @property
    def pressure_reading(self) -> tuple[float, float] | None:
        """The newest sensor reading (time s, absolute pressure Pa), None before the first."""
        return self.sensor.latest()

    def _grow(self) -> None:
        if self.ticks >= self._n_ticks_cap:
            self._n_ticks_cap *= 2
            for name in ("_jt", "_jq", "_jqd", "_jqdd", "_sf"):
                old = getattr(self, name)
                new = np.empty((self._n_ticks_cap, *old.shape[1:]), dtype=old.dtype)
                new[: len(old)] = old
                setattr(self, name, new)
        if self.steps >= self._n_steps_cap:
            self._n_steps_cap *= 2
            for name in ("_tt", "_man", "_cupp", "_sep", "_holding"):
                old = getattr(self, name)
                new = np.empty((self._n_steps_cap, *old.shape[1:]), dtype=old.dtype)
                new[: len(old)] = old
                setattr(self, name, new)

    def step(
        self,
        q_r: np.ndarray,
        qd_r: np.ndarray,
        qdd_r: np.ndarray,
        track: bool = False,
    ) -> None:
        """One physics step towards the reference (rad, rad/s, rad/s², each (6,)); ``track``:
        count this step's tracking error (on ticks) in ``tracking_error_rad``."""
        m, d, dt = self.model, self.data, self.dt
        step = self.steps
        t = step * dt
        if step >= self._n_steps_cap or self.ticks >= self._n_ticks_cap:
            self._grow()
        q, qd = self._q, self._qd
        tool_rot, tool_pos = self._tool_rot, self._tool_pos
        block_rot, block_pos = self._block_rot, self._block_pos
        gb, bb = self._gb, self._bb
        physics, suction, state = self.physics, self.suction, self.state
        mujoco.mj_step1(m, d)
        err = q_r - q
        tick = step % self.ticks_per_period == 0
        if tick and track:
            self.tracking_error_rad = max(self.tracking_error_rad, float(np.abs(err).max()))
        if tick:
            mujoco.mj_fullM(m, d, self._mfull)  # arm inertia refreshed at the controller's 125 Hz
            self._m_arm = self._mfull[:6, :6].copy()
            # UR payload setting: gravity of the configured payload at its centre of gravity
            cog = tool_pos + tool_rot @ self._centre_tool
            mujoco.mj_jac(m, d, self._jacp, None, cog, gb)
            self._tau_payload = self._jacp[:, :6].T @ self._payload_weight
        kp, kd = physics.kp_per_s2, physics.kd_per_s
        tau = (
            self._m_arm @ (qdd_r + kp * err + kd * (qd_r - qd))
            + d.qfrc_bias[:6]
            + self._tau_payload
        )
        ratio = float((np.abs(tau) * self._inv_effort).max())
        if ratio > 1.0:
            self.saturated_steps += 1
            effort = self.scene.effort_max
            tau = np.clip(tau, -effort, effort)
        self.max_torque_ratio = max(self.max_torque_ratio, ratio)
        d.ctrl[:6] = tau
        # -- suction forces (tool_rot, tool_pos, block_rot, block_pos are views into d) --
        forces, points = suction.forces(state, tool_rot, tool_pos, block_rot, block_pos, dt)
        f_total = forces.sum(axis=0)
        mom = (points - block_pos).T @ forces  # Σ r fᵀ: its antisymmetric part is Σ r × f
        torque_block = np.array(
            (mom[1, 2] - mom[2, 1], mom[2, 0] - mom[0, 2], mom[0, 1] - mom[1, 0])
        )
        lever = block_pos - self._grip_com
        torque_grip = -torque_block - np.array(
            (
                lever[1] * f_total[2] - lever[2] * f_total[1],
                lever[2] * f_total[0] - lever[0] * f_total[2],
                lever[0] * f_total[1] - lever[1] * f_total[0],
            )
        )
        ext = self.external_force
        f_block = f_total + ext(t) if ext is not None else f_total
        xfrc = d.xfrc_applied
        xfrc[bb, :3] = f_block
        xfrc[bb, 3:] = torque_block
        xfrc[gb, :3] = -f_total
        xfrc[gb, 3:] = torque_grip
        # -- pneumatics and sensor --
        suction.step_pneumatics(state, dt)
        self.sensor.update(state.p_manifold, t, dt)
        # -- truth --
        rel = (block_pos - tool_pos) @ tool_rot - self._centre_tool
        s = math.sqrt(rel @ rel)
        self._tt[step] = t
        self._man[step] = state.p_manifold
        self._cupp[step] = state.p_cup
        self._sep[step] = s
        n_hold = int(np.count_nonzero((state.compression > 0.0) & (state.p_cup < self._p_cup_hold)))
        self._holding[step] = n_hold
        if n_hold:
            self._t_lost = None
        elif self._t_lost is None:
            self._t_lost = t
        if self.observer is not None:
            self.observer(t, d, state)
        if self.t_drop_s is None and s > physics.separation_m:
            self.t_drop_s = t
            self.t_separation_s = t if self._t_lost is None else self._t_lost
        n_rec = self.ticks
        if tick:
            self._jt[n_rec] = t
            self._jq[n_rec] = q
            self._jqd[n_rec] = qd
        mujoco.mj_step2(m, d)
        if tick:
            mujoco.mj_rnePostConstraint(m, d)
            mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_XBODY, gb, self._acc6, 1)
            self._sf[n_rec] = self._acc6[3:]
            self._jqdd[n_rec] = d.qacc[:6]
            self.ticks = n_rec + 1
        if d.ncon and self.collision is None:
            self._check_collision(t)
        self.steps = step + 1

    def _check_collision(self, t: float) -> None:
        d = self.data
        obstacle_geoms, robot_geoms = self.scene.obstacle_geoms, self.scene.robot_geoms
        for c in range(d.ncon):
            con = d.contact[c]
            if con.dist >= 0.0:
                continue
            g1, g2 = int(con.geom1), int(con.geom2)
            obs = obstacle_geoms.get(g1) or obstacle_geoms.get(g2)
            body = robot_geoms.get(g1) or robot_geoms.get(g2)
            if obs is None or body is None:
                continue
            if body == "block" and self.t_drop_s is not None:
                continue  # a dropped block landing is the drop, not a collision
            self.collision = (t, body, obs)
            break

    def record(self, motion_start_s: float, motion_end_s: float) -> RunRecord:
        """What the steps so far recorded; motion start/end on the run's clock (s)."""
        d = self.data
        pt, pv = self.sensor.readings()
        n, n_rec_ticks = self.steps, self.ticks
        warnings = {int(i): int(d.warning[i].number) for i in range(len(d.warning))}
        return RunRecord(
            joint_t=self._jt[:n_rec_ticks].copy(),
            joint_q=self._jq[:n_rec_ticks].copy(),
            joint_qd=self._jqd[:n_rec_ticks].copy(),
            joint_qdd=self._jqdd[:n_rec_ticks].copy(),
            pressure_t=pt,
            pressure_pa=pv,
            specific_force_tool=self._sf[:n_rec_ticks].copy(),
            truth_t=self._tt[:n].copy(),
            manifold_pa=self._man[:n].copy(),
            cup_pa=self._cupp[:n].copy(),
            separation_m=self._sep[:n].copy(),
            motion_start_s=motion_start_s,
            motion_end_s=motion_end_s,
            t_separation_s=self.t_separation_s,
            t_drop_s=self.t_drop_s,
            cups_holding=self._holding[:n].copy(),
            collision=self.collision,
            saturated_steps=self.saturated_steps,
            max_torque_ratio=self.max_torque_ratio,
            tracking_error_rad=self.tracking_error_rad,
            extras={
                "warnings": {k: v for k, v in warnings.items() if v},
                "p_cup_static_pa": self.p_cup0,
                "p_manifold_static_pa": self.p_man0,
            },
        )


def simulate(
    scene: CellScene,
    physics: TrialPhysics,
    setpoints: Setpoints,
    rng: np.random.Generator,
    hold_after_s: float = 0.0,
    external_force: Callable[[float], np.ndarray] | None = None,
    stop_after_failure_s: float | None = None,
    observer: StepObserver | None = None,
) -> RunRecord:
    """Run the cell: ``settle_s`` at ``setpoints.q[0]``, the setpoints, then ``hold_after_s``.

    Args:
        scene: compiled scene (its block is the grasped block).
        physics: this trial's physics (see :meth:`CellParams.sample_trial`).
        setpoints: joint setpoints at ``physics.command_period_s``.
        rng: generator for the sensor noise (the only randomness inside a run).
        hold_after_s: time to keep holding the last setpoint after the motion.
        external_force: optional ``f(t) -> (3,)`` extra world force (N) on the block centroid
            (pull tests).
        stop_after_failure_s: end the run this long after the drop (None: run to the end).
        observer: optional ``f(t, data, state)`` called every physics step once the step's
            suction forces and pneumatics are computed (rendering records poses with it); it must
            only read ``data`` and ``state``.
    """
    dt = float(scene.model.opt.timestep)
    if abs(setpoints.period_s - physics.command_period_s) > 1e-9:
        raise ValueError(
            f"setpoint period {setpoints.period_s} s differs from the cell's command period "
            f"{physics.command_period_s} s"
        )
    period = physics.command_period_s
    settle = physics.settle_s
    n_settle = round(settle / dt)
    n_motion = round(setpoints.duration_s / dt)
    n_hold = round(hold_after_s / dt)
    n_total = n_settle + n_motion + n_hold
    delay = physics.command_delay_periods * period
    run = CellRun(
        scene, physics, setpoints.q[0], rng, external_force, observer, expected_steps=n_total
    )
    sq, sqd, sqdd = setpoints.q, setpoints.qd, setpoints.qdd
    k_last = sq.shape[0] - 1
    stop_at = n_total
    for step in range(n_total):
        t = step * dt
        # -- reference (servo interpolation of the delayed setpoint stream) --
        tau_m = t - settle - delay
        if tau_m <= 0.0:
            q_r, qd_r, qdd_r = sq[0], sqd[0], sqdd[0]
        else:
            x = tau_m / period
            i = int(x)
            if i >= k_last:
                q_r, qd_r, qdd_r = sq[k_last], sqd[k_last], sqdd[k_last]
            else:
                a = x - i
                q_r = sq[i] + a * (sq[i + 1] - sq[i])
                qd_r = sqd[i] + a * (sqd[i + 1] - sqd[i])
                qdd_r = sqdd[i] + a * (sqdd[i + 1] - sqdd[i])
        dropped_before = run.t_drop_s is not None
        run.step(q_r, qd_r, qdd_r, track=n_settle <= step < n_settle + n_motion)
        if not dropped_before and run.t_drop_s is not None and stop_after_failure_s is not None:
            stop_at = min(n_total, step + round(stop_after_failure_s / dt) + 1)
        if run.steps >= stop_at:
            break
    return run.record(settle, settle + setpoints.duration_s)
