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
    m = scene.model
    dt = float(m.opt.timestep)
    if abs(setpoints.period_s - physics.command_period_s) > 1e-9:
        raise ValueError(
            f"setpoint period {setpoints.period_s} s differs from the cell's command period "
            f"{physics.command_period_s} s"
        )
    d = mujoco.MjData(m)
    qa = np.array(scene.qpos_ids)
    va = np.array(scene.dof_ids)
    if not (np.all(qa == np.arange(6)) and np.all(va == np.arange(6))):
        raise RuntimeError("arm joints must be the first six qpos/dofs of the scene")
    period = physics.command_period_s
    ticks_per_period = round(period / dt)
    settle = physics.settle_s
    n_settle = round(settle / dt)
    n_motion = round(setpoints.duration_s / dt)
    n_hold = round(hold_after_s / dt)
    n_total = n_settle + n_motion + n_hold
    delay = physics.command_delay_periods * period

    # ---- initial state: arm at q0 at rest, block grasped at equilibrium -----------------------
    d.qpos[:6] = setpoints.q[0]
    mujoco.mj_forward(m, d)
    gb, bb = scene.gripper_body, scene.block_body
    tool_rot = d.xmat[gb].reshape(3, 3).copy()
    tool_pos = d.xpos[gb].copy()
    suction = SuctionModel(physics, scene.cup_positions_tool, scene.cup_area_m2)
    p_cup0, p_man0 = _steady_pressures(suction)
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
    block_pos = tool_pos + tool_rot @ centre_tool
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, block_rot.reshape(9))
    bq = scene.block_qpos
    d.qpos[bq : bq + 3] = block_pos
    d.qpos[bq + 3 : bq + 7] = quat
    mujoco.mj_forward(m, d)
    state: SuctionState = suction.initial_state(contact_block, p_cup0, p_man0)
    sensor = PressureSensor(physics, rng, p_man0)

    # ---- recording buffers ------------------------------------------------------------------
    n_ticks = n_total // ticks_per_period + 1
    jt = np.empty(n_ticks)
    jq = np.empty((n_ticks, 6))
    jqd = np.empty((n_ticks, 6))
    jqdd = np.empty((n_ticks, 6))
    sf = np.empty((n_ticks, 3))
    tt = np.empty(n_total)
    man = np.empty(n_total)
    cupp = np.empty((n_total, 4))
    sep = np.empty(n_total)
    holding = np.empty(n_total, dtype=np.int8)
    acc6 = np.zeros(6)
    mfull = np.zeros((m.nv, m.nv))
    jacp = np.zeros((3, m.nv))
    payload_weight = np.array([0.0, 0.0, mass * physics.gravity_m_s2])  # N, world, upwards
    tau_payload = np.zeros(6)
    m_arm = mfull[:6, :6]
    effort = scene.effort_max
    kp, kd = physics.kp_per_s2, physics.kd_per_s
    sq, sqd, sqdd = setpoints.q, setpoints.qd, setpoints.qdd
    k_last = sq.shape[0] - 1
    obstacle_geoms, robot_geoms = scene.obstacle_geoms, scene.robot_geoms
    t_sep: float | None = (
        None  # grasp lost: the start of the no-cup-holding interval before the drop
    )
    t_drop: float | None = None  # drop confirmed: block moved ``separation_m`` from its grasp pose
    t_lost: float | None = None  # start of the current interval in which no cup holds
    # a cup holds while its lip is on the face and it keeps HOLD_FRACTION of its static vacuum
    p_cup_hold = suction.p_atm - HOLD_FRACTION * (suction.p_atm - p_cup0)
    collision: tuple[float, str, str] | None = None
    saturated = 0
    max_ratio = 0.0
    track_err = 0.0
    n_rec_ticks = 0
    n_steps_done = 0
    xfrc = d.xfrc_applied
    stop_at = n_total
    inv_effort = 1.0 / effort
    # views into the MuJoCo data: they follow the simulation without re-slicing every step
    q, qd = d.qpos[:6], d.qvel[:6]
    tool_rot, tool_pos = d.xmat[gb].reshape(3, 3), d.xpos[gb]
    block_rot, block_pos = d.xmat[bb].reshape(3, 3), d.xpos[bb]
    grip_com = d.xipos[gb]

    for step in range(n_total):
        t = step * dt
        mujoco.mj_step1(m, d)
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
        err = q_r - q
        tick = step % ticks_per_period == 0
        if tick and n_settle <= step < n_settle + n_motion:
            track_err = max(track_err, float(np.abs(err).max()))
        if tick:
            mujoco.mj_fullM(m, d, mfull)  # arm inertia refreshed at the controller's 125 Hz
            m_arm = mfull[:6, :6].copy()
            # UR payload setting: gravity of the configured payload at its centre of gravity
            cog = tool_pos + tool_rot @ centre_tool
            mujoco.mj_jac(m, d, jacp, None, cog, gb)
            tau_payload = jacp[:, :6].T @ payload_weight
        tau = m_arm @ (qdd_r + kp * err + kd * (qd_r - qd)) + d.qfrc_bias[:6] + tau_payload
        ratio = float((np.abs(tau) * inv_effort).max())
        if ratio > 1.0:
            saturated += 1
            tau = np.clip(tau, -effort, effort)
        max_ratio = max(max_ratio, ratio)
        d.ctrl[:6] = tau
        # -- suction forces (tool_rot, tool_pos, block_rot, block_pos are views into d) --
        forces, points = suction.forces(state, tool_rot, tool_pos, block_rot, block_pos, dt)
        f_total = forces.sum(axis=0)
        mom = (points - block_pos).T @ forces  # Σ r fᵀ: its antisymmetric part is Σ r × f
        torque_block = np.array(
            (mom[1, 2] - mom[2, 1], mom[2, 0] - mom[0, 2], mom[0, 1] - mom[1, 0])
        )
        lever = block_pos - grip_com
        torque_grip = -torque_block - np.array(
            (
                lever[1] * f_total[2] - lever[2] * f_total[1],
                lever[2] * f_total[0] - lever[0] * f_total[2],
                lever[0] * f_total[1] - lever[1] * f_total[0],
            )
        )
        f_block = f_total + external_force(t) if external_force is not None else f_total
        xfrc[bb, :3] = f_block
        xfrc[bb, 3:] = torque_block
        xfrc[gb, :3] = -f_total
        xfrc[gb, 3:] = torque_grip
        # -- pneumatics and sensor --
        suction.step_pneumatics(state, dt)
        sensor.update(state.p_manifold, t, dt)
        # -- truth --
        rel = (block_pos - tool_pos) @ tool_rot - centre_tool
        s = math.sqrt(rel @ rel)
        tt[step] = t
        man[step] = state.p_manifold
        cupp[step] = state.p_cup
        sep[step] = s
        n_hold = int(np.count_nonzero((state.compression > 0.0) & (state.p_cup < p_cup_hold)))
        holding[step] = n_hold
        if n_hold:
            t_lost = None
        elif t_lost is None:
            t_lost = t
        if observer is not None:
            observer(t, d, state)
        if t_drop is None and s > physics.separation_m:
            t_drop = t
            t_sep = t if t_lost is None else t_lost
            if stop_after_failure_s is not None:
                stop_at = min(n_total, step + round(stop_after_failure_s / dt) + 1)
        if tick:
            jt[n_rec_ticks] = t
            jq[n_rec_ticks] = q
            jqd[n_rec_ticks] = qd
        mujoco.mj_step2(m, d)
        if tick:
            mujoco.mj_rnePostConstraint(m, d)
            mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_XBODY, gb, acc6, 1)
            sf[n_rec_ticks] = acc6[3:]
            jqdd[n_rec_ticks] = d.qacc[:6]
            n_rec_ticks += 1
        if d.ncon and collision is None:
            for c in range(d.ncon):
                con = d.contact[c]
                if con.dist >= 0.0:
                    continue
                g1, g2 = int(con.geom1), int(con.geom2)
                obs = obstacle_geoms.get(g1) or obstacle_geoms.get(g2)
                body = robot_geoms.get(g1) or robot_geoms.get(g2)
                if obs is None or body is None:
                    continue
                if body == "block" and t_drop is not None:
                    continue  # a dropped block landing is the drop, not a collision
                collision = (t, body, obs)
                break
        n_steps_done = step + 1
        if n_steps_done >= stop_at:
            break
    pt, pv = sensor.readings()
    n = n_steps_done
    warnings = {int(i): int(d.warning[i].number) for i in range(len(d.warning))}
    return RunRecord(
        joint_t=jt[:n_rec_ticks].copy(),
        joint_q=jq[:n_rec_ticks].copy(),
        joint_qd=jqd[:n_rec_ticks].copy(),
        joint_qdd=jqdd[:n_rec_ticks].copy(),
        pressure_t=pt,
        pressure_pa=pv,
        specific_force_tool=sf[:n_rec_ticks].copy(),
        truth_t=tt[:n].copy(),
        manifold_pa=man[:n].copy(),
        cup_pa=cupp[:n].copy(),
        separation_m=sep[:n].copy(),
        motion_start_s=settle,
        motion_end_s=settle + setpoints.duration_s,
        t_separation_s=t_sep,
        t_drop_s=t_drop,
        cups_holding=holding[:n].copy(),
        collision=collision,
        saturated_steps=saturated,
        max_torque_ratio=max_ratio,
        tracking_error_rad=track_err,
        extras={
            "warnings": {k: v for k, v in warnings.items() if v},
            "p_cup_static_pa": p_cup0,
            "p_manifold_static_pa": p_man0,
        },
    )
