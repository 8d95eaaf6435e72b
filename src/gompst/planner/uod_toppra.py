"""The practitioner's baseline: an up-over-down path timed by TOPP-RA (presets ``uod-toppra``,
``uod-toppra-multimodal``).

What industry (and Pham & Pham, "Critically fast pick-and-place with suction cups", ICRA 2019)
would use instead of an SQP: a fixed geometric path, retimed time-optimally.

1. **Path** (:func:`up_over_down_path`): a vertical lift from the start's tool pose to a clearance
   height above every obstacle with the held block below the cups, a traverse, a vertical descent
   to the goal's tool pose; joint waypoints by the project's IK (each seeded at the previous one),
   joined by toppra's cubic spline (chord-length parameter). The spline is collision-checked with
   the coal model at ``check_samples`` configurations; the clearance height is raised until it is
   free.
2. **Timing** (:func:`parameterise`): TOPP-RA (``toppra``, seidel solver, collocation on a
   uniform grid) under the joint velocity and acceleration limits and, for ``-multimodal``, the
   suction polytope (:class:`SpecificForcePolytope`): ``s = a(σ) σ̈ + b(σ) σ̇² + c(σ)`` must
   satisfy the faces of :class:`gompst.constraints.suction_polytope.SuctionPolytope`.
3. **Executable setpoints** (:func:`retime`): TOPP-RA has no jerk limit (its path acceleration is
   bang-bang). The path parameter's time law ``σ(t)`` is box-filtered over a window ``τ``
   (``σ̃(t) = (1/τ) ∫_{t−τ}^{t} σ``, same path, continuous acceleration, duration ``T + τ``) and
   uniformly slowed by ``k`` — ``τ`` and ``k`` chosen to minimise the duration with the peak
   velocity, acceleration and jerk (sampled at 4 ms) within the limits. The result is written at
   the planner's ``t_step`` as the double integrator every other plan is (one idle step at rest,
   then the exact joint velocities at the steps and their step-average accelerations), the
   trapezoid rule's ~1e-4 rad end drift removed by a minimum-norm acceleration correction.
4. **The independent check** (:func:`gompst.planner.feasibility.check_feasibility`: limits, jerk,
   collision on the setpoint stream, the multimodal bound for ``-multimodal``) decides; a failure
   slows the time law by ``slow_down`` and checks again, up to ``planner.max_motion_time_s``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import toppra
from toppra.constraint import (
    DiscretizationType,
    JointAccelerationConstraint,
    JointVelocityConstraint,
    LinearConstraint,
)

from gompst.constraints.suction_polytope import SuctionPolytope
from gompst.planner.feasibility import FeasibilityReport
from gompst.planner.settings import PlannerSettings, UODToppraSettings
from gompst.planner.trajectory import Trajectory
from gompst.robot.model import RobotModel

__all__ = [
    "JERK_SAMPLE_S",
    "PathNotFound",
    "RetimedMotion",
    "SpecificForcePolytope",
    "TimeLaw",
    "UODPath",
    "discretise",
    "parameterise",
    "path_coefficients",
    "retime",
    "up_over_down_path",
]

#: Sampling step of the continuous time law when its peak rates are estimated (s).
JERK_SAMPLE_S = 0.004


class PathNotFound(RuntimeError):
    """No collision-free up-over-down path (or an IK waypoint failed); the message says why."""


@dataclass(frozen=True)
class UODPath:
    """The geometric path: ``spline`` (a ``toppra.SplineInterpolator`` over ``σ ∈ [0, length]``,
    joint space, rad), its joint ``waypoints`` (M, 6), the traverse height ``clearance_z_m``
    (tool origin, world z, m), how often it was ``raised`` and the smallest signed distance
    along it (m, inf without obstacles)."""

    spline: Any
    waypoints: np.ndarray
    clearance_z_m: float
    raised: int
    min_distance_m: float

    @property
    def length(self) -> float:
        return float(self.spline.path_interval[1])

    def derivative(self, sigma: np.ndarray, order: int) -> np.ndarray:
        """(N, 6) ``d^order q / dσ^order`` at ``sigma`` (order 0..3; the cubic's third
        derivative is piecewise constant)."""
        if order <= 2:
            return np.asarray(self.spline(sigma, order))
        return np.asarray(self.spline.cspl.derivative(3)(sigma))


def _pose_at_height(pose, z: float):
    import pinocchio as pin

    translation = pose.translation.copy()
    translation[2] = z
    return pin.SE3(pose.rotation.copy(), translation)


def up_over_down_path(
    robot: RobotModel,
    start_q: np.ndarray,
    goal_q: np.ndarray,
    *,
    obstacle_top_z: float | None,
    block_height_m: float,
    collision: Any,
    margin_m: float,
    cfg: UODToppraSettings,
) -> UODPath:
    """The up-over-down joint path from ``start_q`` to ``goal_q`` (6,) rad.

    ``obstacle_top_z``: the highest obstacle top (world z, m; None without obstacles);
    ``block_height_m``: the held block's height below the cups; ``collision``: an object with
    ``all_distances(q (N, 6)) -> (N, P)`` (a :class:`~gompst.constraints.collision.
    CollisionConstraint`) or None; ``margin_m`` the distance to keep. Raises
    :class:`PathNotFound` when an IK waypoint fails, the spline leaves the joint limits, or no
    clearance height up to ``max_raises`` raises is collision-free.
    """
    start_pose, goal_pose = robot.tool_pose(start_q), robot.tool_pose(goal_q)
    z_start, z_goal = float(start_pose.translation[2]), float(goal_pose.translation[2])
    base = max(z_start, z_goal)
    if obstacle_top_z is not None:
        base = max(base, obstacle_top_z + block_height_m)
    base += cfg.clearance_m
    last_reason = ""
    data = robot.new_data()
    start_q, goal_q = np.asarray(start_q, dtype=float), np.asarray(goal_q, dtype=float)
    for raised in range(cfg.max_raises + 1):
        z_top = base + raised * cfg.clearance_step_m
        fractions = np.arange(1, cfg.vertical_points + 2) / (cfg.vertical_points + 1)
        # the lift is solved upwards from the start, the descent upwards from the goal (each IK
        # seeded at its neighbour, so both stay on their end's branch) and then reversed
        lift = _ik_chain(robot, start_pose, start_q, z_start + fractions * (z_top - z_start), data)
        descent = _ik_chain(robot, goal_pose, goal_q, z_goal + fractions * (z_top - z_goal), data)
        if isinstance(lift, str) or isinstance(descent, str):
            raise PathNotFound(lift if isinstance(lift, str) else descent)
        waypoints = np.array([start_q, *lift, *descent[::-1], goal_q], dtype=float)
        chord = np.concatenate(
            [[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))]
        )
        spline = toppra.SplineInterpolator(chord, waypoints)
        sigma = np.linspace(0.0, chord[-1], cfg.check_samples)
        q = np.asarray(spline(sigma))
        outside = (q < robot.q_min - 1e-9) | (q > robot.q_max + 1e-9)
        if np.any(outside):
            k, j = np.argwhere(outside)[0]
            raise PathNotFound(f"the spline leaves joint {j}'s limits at sample {k}")
        if collision is None:
            return UODPath(spline, waypoints, z_top, raised, math.inf)
        d = np.asarray(collision.all_distances(q))
        low = float(d.min()) if d.size else math.inf
        if low >= margin_m:
            return UODPath(spline, waypoints, z_top, raised, low)
        t, p = np.unravel_index(int(np.argmin(d)), d.shape)
        last_reason = (
            f"at traverse height {z_top:.3f} m: {collision.pair_names[p]} at {low:.4f} m "
            f"(sample {t} of {cfg.check_samples}, margin {margin_m} m)"
        )
    raise PathNotFound(
        f"no collision-free up-over-down path after {cfg.max_raises} raises; {last_reason}"
    )


def _ik_chain(robot: RobotModel, pose, q_end: np.ndarray, heights: np.ndarray, data):
    """Joint configurations (list of (6,)) of ``pose`` moved to each of ``heights`` in turn, each
    IK seeded at the previous solution (from ``q_end``); a reason string if one fails."""
    from gompst.robot.ik import solve_ik

    out, seed = [], q_end
    for z in heights:
        res = solve_ik(robot, _pose_at_height(pose, float(z)), seed, restarts=0, data=data)
        if not res.ok:
            return f"IK of the up-over-down waypoint at z = {z:.3f} m failed ({res.status.value})"
        out.append(res.q)
        seed = res.q
    return out


def path_coefficients(
    robot: RobotModel, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``a, b, c`` (N, 3) of ``s = a σ̈ + b σ̇² + c`` along a path with ``q(σ)``, ``q'(σ)``,
    ``q''(σ)`` (N, 6) (tool frame, m/s²).

    ``s(q, q̇, q̈) = A(q) q̈ + q̇ᵀ B(q) q̇ + f(q)`` (affine in the acceleration, quadratic in the
    velocity), and along the path ``q̇ = q' σ̇``, ``q̈ = q' σ̈ + q'' σ̇²``. So, exactly, with the
    project's specific force: ``c = s(q, 0, 0)``, ``a = A q' = s(q, 0, q') − c`` and
    ``b = A q'' + q'ᵀ B q' = s(q, q', q'') − c`` — toppra's ``SecondOrderConstraint`` trick,
    vectorised over the grid.
    """
    from gompst.robot.specific_force import specific_force

    zero = np.zeros_like(q)
    c = specific_force(robot, q, zero, zero)
    a = specific_force(robot, q, zero, dq) - c
    b = specific_force(robot, q, dq, ddq) - c
    return a, b, c


class SpecificForcePolytope(LinearConstraint):
    """toppra constraint ``F (a u + b x + c) ≤ g`` with ``u = σ̈``, ``x = σ̇²``: the specific force
    along the path inside a :class:`SuctionPolytope` (``F, g`` its faces, the same at every
    gridpoint; collocation: enforced at the gridpoints)."""

    def __init__(self, robot: RobotModel, polytope: SuctionPolytope) -> None:
        super().__init__()
        self.robot = robot
        self.polytope = polytope
        self.identical = True
        self.set_discretization_type(DiscretizationType.Collocation)

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        grid = np.asarray(gridpoints, dtype=float)
        a, b, c = path_coefficients(
            self.robot, np.asarray(path(grid)), np.asarray(path(grid, 1)), np.asarray(path(grid, 2))
        )
        return a, b, c, self.polytope.normals, self.polytope.offsets, None, None


@dataclass(frozen=True)
class TimeLaw:
    """TOPP-RA's time law of the path parameter: gridpoints ``sigma`` (N+1,), path velocities
    ``sd`` (N+1,), constant path accelerations ``sdd`` (N,) per interval, interval start
    ``times`` (N+1,) s and the running integral ``area`` (N+1,) of σ(t) (for the box filter)."""

    sigma: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    times: np.ndarray
    area: np.ndarray

    @classmethod
    def from_grid(cls, sigma: np.ndarray, sd: np.ndarray) -> TimeLaw:
        ds = np.diff(sigma)
        sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * ds)
        dt = 2.0 * ds / (sd[:-1] + sd[1:])
        times = np.concatenate([[0.0], np.cumsum(dt)])
        pieces = sigma[:-1] * dt + 0.5 * sd[:-1] * dt**2 + sdd * dt**3 / 6.0
        area = np.concatenate([[0.0], np.cumsum(pieces)])
        return cls(sigma, sd, sdd, times, area)

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """``σ, σ̇, σ̈`` and the integral ``∫₀ᵗ σ`` at times ``t`` (any shape, s; at rest before
        0 and after the end)."""
        t = np.asarray(t, dtype=float)
        n = self.sdd.size
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, n - 1)
        dt = np.clip(t, 0.0, self.duration) - self.times[i]
        u = self.sdd[i]
        sigma = self.sigma[i] + self.sd[i] * dt + 0.5 * u * dt**2
        sd = self.sd[i] + u * dt
        area = self.area[i] + self.sigma[i] * dt + 0.5 * self.sd[i] * dt**2 + u * dt**3 / 6.0
        after = t > self.duration
        area = np.where(after, self.area[-1] + self.sigma[-1] * (t - self.duration), area)
        before = t < 0.0
        outside = before | after
        return (
            np.where(before, 0.0, sigma),
            np.where(outside, 0.0, sd),
            np.where(outside, 0.0, u),
            np.where(before, 0.0, area),
        )

    def smoothed(self, t: np.ndarray, tau: float) -> tuple[np.ndarray, ...]:
        """``σ̃, σ̃̇, σ̃̈, σ̃⃛`` of the box-filtered law ``σ̃(t) = (1/τ) ∫_{t−τ}^{t} σ`` (τ = 0:
        the law itself, third derivative 0), duration ``T + τ``."""
        sig, sd, sdd, area = self.evaluate(t)
        if tau == 0.0:
            return sig, sd, sdd, np.zeros_like(sig)
        sig0, sd0, sdd0, area0 = self.evaluate(np.asarray(t) - tau)
        return (area - area0) / tau, (sig - sig0) / tau, (sd - sd0) / tau, (sdd - sdd0) / tau


def parameterise(
    path: UODPath, robot: RobotModel, polytope: SuctionPolytope | None, gridpoints: int
) -> tuple[TimeLaw | None, str]:
    """TOPP-RA's rest-to-rest time law of ``path`` under the joint velocity and acceleration
    limits (and the suction ``polytope`` if given): ``(law, "")`` or ``(None, reason)``."""
    constraints = [
        JointVelocityConstraint(np.stack([-robot.qd_max, robot.qd_max], axis=1)),
        JointAccelerationConstraint(np.stack([-robot.qdd_max, robot.qdd_max], axis=1)),
    ]
    if polytope is not None:
        constraints.append(SpecificForcePolytope(robot, polytope))
    grid = np.linspace(0.0, path.length, gridpoints + 1)
    algo = toppra.algorithm.TOPPRA(
        constraints, path.spline, gridpoints=grid, solver_wrapper="seidel"
    )
    _, sd, _ = algo.compute_parameterization(0.0, 0.0)
    code = algo.problem_data.return_code
    if (
        sd is None
        or not np.all(np.isfinite(sd))
        or code != toppra.algorithm.ParameterizationReturnCode.Ok
    ):
        return None, f"TOPP-RA found no parameterisation of the path ({code})"
    sd = np.maximum(np.asarray(sd, dtype=float), 0.0)
    sd[0] = sd[-1] = 0.0
    return TimeLaw.from_grid(grid, sd), ""


def _rates(path: UODPath, law: TimeLaw, tau: float, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """Joint ``q̇, q̈, q⃛`` (N, 6) of the smoothed law at law times ``t`` (unscaled)."""
    sig, sd, sdd, sddd = (v[:, None] for v in law.smoothed(t, tau))
    s = sig[:, 0]
    d1, d2, d3 = (path.derivative(s, k) for k in (1, 2, 3))
    qd = d1 * sd
    qdd = d1 * sdd + d2 * sd**2
    qddd = d1 * sddd + 3.0 * d2 * sd * sdd + d3 * sd**3
    return qd, qdd, qddd


def choose_smoothing(
    path: UODPath, law: TimeLaw, robot: RobotModel, cfg: UODToppraSettings
) -> tuple[float, float]:
    """``(τ, k)``: the box width (s) and slow-down (≥ 1) of the shortest duration ``k (T + τ)``
    whose sampled peak velocity, acceleration and jerk (scaling as 1/k, 1/k², 1/k³) are within the
    limits, over ``τ`` in steps of ``smoothing_step_s`` up to ``max_smoothing_s``."""
    best = (math.inf, 0.0, 1.0)
    n_tau = max(1, round(cfg.max_smoothing_s / cfg.smoothing_step_s))
    for m in range(1, n_tau + 1):
        tau = m * cfg.smoothing_step_s
        end = law.duration + tau
        t = np.linspace(0.0, end, math.ceil(end / JERK_SAMPLE_S) + 1)
        qd, qdd, qddd = _rates(path, law, tau, t)
        k = max(
            1.0,
            float(np.max(np.abs(qd) / robot.qd_max)),
            float(np.max(np.abs(qdd) / robot.qdd_max)) ** 0.5,
            float(np.max(np.abs(qddd) / robot.qddd_max)) ** (1.0 / 3.0),
        )
        if k * end < best[0]:
            best = (k * end, tau, k)
    return best[1], best[2]


def discretise(
    path: UODPath,
    law: TimeLaw,
    tau: float,
    scale: float,
    dt: float,
    start_q: np.ndarray,
    goal_q: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The double-integrator waypoints ``q, q̇, q̈`` (H+1, 6) at ``dt`` of the law smoothed over
    ``tau`` and slowed by at least ``scale`` (rounded up so the motion fills whole steps), and the
    slow-down used.

    Waypoint 0 is the start at rest with zero acceleration (the idle first step every plan of
    this project has); waypoint ``j + 1`` carries the exact joint velocity at motion time ``j dt``
    and, as its acceleration, the average over the step (so velocity, acceleration and jerk limits
    of the continuous motion carry over). Positions follow by integration; their end drift from
    ``goal_q`` is removed by the minimum-norm acceleration change that keeps the end at rest.
    """
    length = law.duration + tau
    n = max(1, math.ceil(scale * length / dt - 1e-9))
    scale = n * dt / length
    t_law = np.arange(n + 1) * dt / scale
    sig, sd, _, _ = law.smoothed(t_law, tau)
    knot_qd = np.asarray(path.derivative(sig, 1)) * (sd / scale)[:, None]
    knot_qd[0] = 0.0
    knot_qd[-1] = 0.0
    horizon = n + 1
    qdd = np.zeros((horizon + 1, 6))
    qdd[1:horizon] = np.diff(knot_qd, axis=0) / dt
    q, qd = _integrate(start_q, qdd, dt)
    drift = q[-1] - np.asarray(goal_q, dtype=float)
    # accelerations e_m (m = 1..H-1) with Σ e_m = 0 and dt² Σ e_m (H − m − ½) = −drift
    m = np.arange(1, horizon)
    lhs = np.stack([np.ones_like(m, dtype=float), dt * dt * (horizon - m - 0.5)])
    rhs = np.stack([np.zeros(6), -drift])
    qdd[1:horizon] += lhs.T @ np.linalg.solve(lhs @ lhs.T, rhs)
    q, qd = _integrate(start_q, qdd, dt)
    return q, qd, qdd, float(scale)


def _integrate(start_q: np.ndarray, qdd: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities (H+1, 6) of the double integrator from ``start_q`` at rest."""
    qd = np.zeros_like(qdd)
    qd[1:] = np.cumsum(qdd[:-1] * dt, axis=0)
    q = np.empty_like(qdd)
    q[0] = start_q
    q[1:] = start_q + np.cumsum(qd[:-1] * dt + 0.5 * qdd[:-1] * dt * dt, axis=0)
    return q, qd


def peak_jerk_ratio(qdd: np.ndarray, dt: float, qddd_max: np.ndarray) -> float:
    """Largest ``|q̈_{t+1} − q̈_t| / dt`` of waypoints (H+1, 6) over the joint jerk limit."""
    if qdd.shape[0] < 2:
        return 0.0
    return float(np.max(np.abs(np.diff(qdd, axis=0)) / dt / qddd_max))


@dataclass(frozen=True)
class RetimedMotion:
    """The outcome of :func:`retime`: ``trajectory`` (None if none passed), the last
    ``report``, the smoothing window ``tau_s``, the slow-down ``scale``, the number of
    ``checks`` run, TOPP-RA's own duration ``toppra_time_s`` and the peak jerk ratio of TOPP-RA's
    law written at ``t_step`` without smoothing (``raw_peak_jerk_ratio``)."""

    q: np.ndarray | None
    qd: np.ndarray | None
    qdd: np.ndarray | None
    report: FeasibilityReport
    tau_s: float
    scale: float
    checks: int
    toppra_time_s: float
    raw_peak_jerk_ratio: float


def retime(
    path: UODPath,
    law: TimeLaw,
    robot: RobotModel,
    settings: PlannerSettings,
    dt: float,
    start_q: np.ndarray,
    goal_q: np.ndarray,
    *,
    collision: Any,
    suction: tuple = (),
) -> RetimedMotion:
    """Smooth, write at ``dt`` and check (see the module text), slowing by
    ``uod_toppra.slow_down`` per failed check until it passes or the motion exceeds
    ``max_motion_time_s``."""
    from gompst.planner.session import check_plan

    cfg = settings.uod_toppra
    tau, scale = choose_smoothing(path, law, robot, cfg)
    raw = discretise(path, law, 0.0, 1.0, dt, start_q, goal_q)
    raw_jerk = peak_jerk_ratio(raw[2], dt, robot.qddd_max)
    checks = 0
    while True:
        q, qd, qdd, scale = discretise(path, law, tau, scale, dt, start_q, goal_q)
        checks += 1
        report = check_plan(
            q, qd, qdd, dt, robot, settings, start_q, goal_q, collision=collision, suction=suction
        )
        if report.feasible:
            return RetimedMotion(q, qd, qdd, report, tau, scale, checks, law.duration, raw_jerk)
        if (q.shape[0] - 1) * dt * cfg.slow_down > settings.max_motion_time_s:
            return RetimedMotion(
                None, None, None, report, tau, scale, checks, law.duration, raw_jerk
            )
        scale *= cfg.slow_down


def plan_uod(
    resolved: Any, robot: RobotModel, settings: PlannerSettings, t0: float, models: Any = None
):
    """Plan a resolved ``uod-toppra*`` request (a :class:`gompst.planner.session.
    ResolvedRequest`); returns a :class:`gompst.planner.session.PlanResult` (infeasible with
    the reason when the path, TOPP-RA or the independent check fails). ``models``: where the
    model file is read (a :class:`gompst.planner.presets.ModelSource`; None: from disk)."""
    from gompst.planner.session import (
        PlanResult,
        PlanStatus,
        collision_constraint,
        preset_suction_constraint,
        rest_violation,
    )

    req = resolved.request
    dt = resolved.t_step_s
    cfg = settings.uod_toppra
    start_q, goal_q = resolved.start_q, resolved.goal_q
    suction = preset_suction_constraint(req, robot, dt, models)
    collision = collision_constraint(req.problem, robot, req.mass_kg, settings, dt)
    checks = tuple(c for c in (suction,) if c is not None)
    timings: dict[str, float] = {}

    def infeasible(reason: str, worst: float = math.inf, **kw: Any) -> PlanResult:
        return PlanResult(
            status=PlanStatus.INFEASIBLE,
            trajectory=None,
            motion_time_s=None,
            compute_time_s=time.perf_counter() - t0,
            iterations=kw.pop("iterations", 0),
            qp_solves=0,
            worst_violation=worst,
            reason=reason,
            timings=timings,
            **kw,
        )

    at_rest = rest_violation([c for c in (collision, suction) if c is not None], start_q, goal_q)
    if at_rest is not None:
        return infeasible(at_rest[0], at_rest[1])
    tic = time.perf_counter()
    problem = req.problem
    top = max((b.top_z for b in problem.obstacles), default=None)
    block_h = problem.block(req.mass_kg).size_m[2] if req.mass_kg is not None else 0.0
    try:
        path = up_over_down_path(
            robot,
            start_q,
            goal_q,
            obstacle_top_z=top,
            block_height_m=float(block_h),
            collision=collision,
            margin_m=settings.collision_margin_m,
            cfg=cfg,
        )
    except PathNotFound as exc:
        timings["path_s"] = time.perf_counter() - tic
        return infeasible(str(exc))
    timings["path_s"] = time.perf_counter() - tic
    tic = time.perf_counter()
    polytope = None
    if suction is not None:
        polytope = SuctionPolytope.inscribed(
            suction.coeffs,
            suction.theta_max_rad,
            n_polar=cfg.polytope_polar,
            azimuths=cfg.polytope_azimuths,
        )
    law, why = parameterise(path, robot, polytope, cfg.gridpoints)
    timings["toppra_s"] = time.perf_counter() - tic
    if law is None:
        return infeasible(why)
    tic = time.perf_counter()
    motion = retime(
        path, law, robot, settings, dt, start_q, goal_q, collision=collision, suction=checks
    )
    timings["retime_s"] = time.perf_counter() - tic
    if motion.q is None:
        return infeasible(
            f"no executable timing within {settings.max_motion_time_s} s after {motion.checks} "
            f"checks: {motion.report.reason}",
            motion.report.worst_violation,
            report=motion.report,
            iterations=motion.checks,
        )
    horizon = motion.q.shape[0] - 1
    compute = time.perf_counter() - t0
    metadata = {
        "planner": req.planner,
        "problem": problem.name,
        "mass_kg": req.mass_kg,
        "d_safe": None,
        "h": None,
        "model_path": None if req.model_path is None else str(req.model_path),
        "horizon": horizon,
        "qp_solves": 0,
        "compute_time_s": compute,
        "collision_margin_m": settings.collision_margin_m,
        "start_q": start_q.tolist(),
        "goal_q": goal_q.tolist(),
        "clearance_z_m": path.clearance_z_m,
        "clearance_raises": path.raised,
        "toppra_time_s": motion.toppra_time_s,
        "smoothing_s": motion.tau_s,
        "time_scale": motion.scale,
        "raw_peak_jerk_ratio": motion.raw_peak_jerk_ratio,
        "peak_jerk_ratio": peak_jerk_ratio(motion.qdd, dt, robot.qddd_max),
        "polytope_faces": None if polytope is None else polytope.n_faces,
        "polytope_radial_error": None if polytope is None else polytope.radial_error,
    }
    traj = Trajectory(dt, motion.q, motion.qd, motion.qdd, metadata)
    return PlanResult(
        status=PlanStatus.FEASIBLE,
        trajectory=traj,
        motion_time_s=traj.motion_time_s,
        compute_time_s=compute,
        iterations=motion.checks,
        qp_solves=0,
        worst_violation=motion.report.worst_violation,
        reason="",
        horizon=horizon,
        report=motion.report,
        timings=timings,
    )
