"""The planner's Python API: ``plan(PlanRequest, robot, params) -> PlanResult``.

Pipeline of one request:

1. Validate the inputs (``t_step`` a positive multiple of the controller period, start inside
   the joint limits, goal reachable — a tool-pose goal is solved by IK with the rotation about
   the suction axis left free, seeded at the start); bad input raises :class:`PlanInputError`.
2. Build the non-linear constraints: collision (links, gripper and held block against the
   problem's obstacles, margin ``planner.collision_margin_m``) and the preset's suction
   constraint (:mod:`gompst.planner.presets`). A start or goal in collision, or a suction
   constraint already violated at rest, makes the plan infeasible at once (status and reason).
3. Time optimisation (:mod:`gompst.planner.horizon`) over SQP solves (:mod:`gompst.planner.sqp`)
   of one compiled QP (:mod:`gompst.planner.qp`), reused from the :class:`~gompst.planner.qp.
   QPCache` when a problem of the same structure was planned before.
4. The independent check (:mod:`gompst.planner.feasibility`) decides the status.
"""

from __future__ import annotations

import enum
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from gompst.constraints.base import TrajectoryConstraint
from gompst.planner.feasibility import FeasibilityReport, check_feasibility
from gompst.planner.horizon import (
    grown_horizon,
    interpolate_warm_start,
    ruckig_time_optimal,
    search_horizon,
)
from gompst.planner.presets import PRESETS, PresetError, suction_constraint
from gompst.planner.qp import GroupStructure, LinearLimits, QPCache, QPStructure
from gompst.planner.sqp import (
    SQPResult,
    SQPSettings,
    constraint_columns,
    default_trust_scale,
    run_sqp,
)
from gompst.planner.trajectory import Trajectory
from gompst.robot.model import BlockSpec, RobotModel

log = logging.getLogger(__name__)

__all__ = [
    "PlanInputError",
    "PlanRequest",
    "PlanResult",
    "PlanStatus",
    "PlannerSettings",
    "plan",
]


class PlanInputError(ValueError):
    """The request cannot be planned as given (names the field): exit code 2 of ``gompst plan``."""


class PlanStatus(enum.Enum):
    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"


@dataclass(frozen=True)
class PlanRequest:
    """One planning query.

    ``problem``: a :class:`gompst.experiments.problems.Problem` (start, goal, obstacles);
    ``planner``: one of :data:`~gompst.planner.presets.PRESETS`; ``mass_kg``: held mass (kg; for
    ``jgomp`` only used for the block's collision geometry, default ``object.default_mass_kg``);
    ``model_path``: the preset's model file; ``d_safe``: GOMP-ST threshold in [0, 1);
    ``t_step_s``: waypoint spacing (s, default ``planner.t_step_s``).
    """

    problem: Any
    planner: str = "jgomp"
    mass_kg: float | None = None
    model_path: Path | str | None = None
    d_safe: float | None = None
    t_step_s: float | None = None


@dataclass
class PlanResult:
    """Typed outcome. ``trajectory`` is None when infeasible; times in s; ``worst_violation`` in
    the units of the worst check (see ``report``)."""

    status: PlanStatus
    trajectory: Trajectory | None
    motion_time_s: float | None
    compute_time_s: float
    iterations: int
    qp_solves: int
    worst_violation: float
    reason: str = ""
    horizon: int | None = None
    report: FeasibilityReport | None = None
    tried_horizons: dict[int, str] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        return self.status is PlanStatus.FEASIBLE


@dataclass(frozen=True)
class PlannerSettings:
    """Planner knobs from the ``planner`` config group (``conf/planner/default.yaml``)."""

    t_step_s: float = 0.024
    collision_margin_m: float = 0.01
    pairs_per_waypoint: int = 3
    max_motion_time_s: float = 6.0
    horizon_growth: float = 1.1
    capacity_block: int = 4
    scaled_estimate: bool = False
    horizon_gallop: bool = True
    cold_retries: int = 0
    min_acceleration_estimate: bool = False
    warm_from_failures: bool = True
    reference_start: bool = True
    solver: str = "CLARABEL"
    #: Clarabel settings applied to every QP solve (``planner.solver_options``)
    solver_options: dict = field(
        default_factory=lambda: {
            "iterative_refinement_enable": False,
            "tol_gap_abs": 1e-6,
            "tol_gap_rel": 1e-6,
        }
    )
    sqp: SQPSettings = field(default_factory=SQPSettings)

    @classmethod
    def from_config(cls, cfg: Any) -> PlannerSettings:
        """From a composed params object (reads ``planner.*``; missing optional keys default)."""
        from omegaconf import OmegaConf

        from gompst.config import ConfigError

        node = OmegaConf.select(cfg, "planner") if OmegaConf.is_config(cfg) else None
        planner = OmegaConf.to_container(node, resolve=True) if node is not None else {}
        values: dict[str, Any] = {}
        keys = (
            ("t_step_s", float),
            ("collision_margin_m", float),
            ("pairs_per_waypoint", int),
            ("max_motion_time_s", float),
            ("horizon_growth", float),
            ("capacity_block", int),
            ("scaled_estimate", bool),
            ("horizon_gallop", bool),
            ("cold_retries", int),
            ("min_acceleration_estimate", bool),
            ("warm_from_failures", bool),
            ("reference_start", bool),
            ("solver", str),
        )
        for key, kind in keys:
            if key in planner:
                v = planner[key]
                if kind is float and isinstance(v, int) and not isinstance(v, bool):
                    v = float(v)
                if not isinstance(v, kind) or (isinstance(v, bool) and kind is not bool):
                    raise ConfigError(f"config key 'planner.{key}' must be {kind.__name__}")
                values[key] = v
        # read by the experiment stages, not the planner itself
        known = {key for key, _ in keys} | {"solver_options", "sqp", "d_safe", "h"}
        for key in planner:
            if key not in known:
                raise ConfigError(f"config key 'planner.{key}' is not a planner setting")
        if "solver_options" in planner:
            options = planner["solver_options"] or {}
            if not isinstance(options, dict):
                raise ConfigError("config key 'planner.solver_options' must be a mapping")
            values["solver_options"] = dict(options)
        sqp_cfg = planner.get("sqp", {}) or {}
        sqp_fields = SQPSettings.__dataclass_fields__
        for key in sqp_cfg:
            if key not in sqp_fields:
                raise ConfigError(f"config key 'planner.sqp.{key}' is not an SQP setting")
        sqp = SQPSettings(**{k: type(getattr(SQPSettings(), k))(v) for k, v in sqp_cfg.items()})
        settings = cls(**values, sqp=sqp)
        if settings.solver != "CLARABEL":
            raise ConfigError(
                f"config key 'planner.solver' must be CLARABEL, got {settings.solver!r} (OSQP "
                "was measured unreliable on these QPs: docs/planner.md)"
            )
        if settings.horizon_growth <= 1.0:
            raise ConfigError("config key 'planner.horizon_growth' must be > 1")
        return settings


# ---------------------------------------------------------------------- problem access
def _problem_attr(problem: Any, *names: str) -> Any:
    for name in names:
        if isinstance(problem, dict) and name in problem:
            return problem[name]
        if hasattr(problem, name):
            return getattr(problem, name)
    return None


def _vector6(value: Any, field_name: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PlanInputError(f"problem field '{field_name}': not numeric ({exc})") from None
    if arr.shape != (6,) or not np.all(np.isfinite(arr)):
        raise PlanInputError(
            f"problem field '{field_name}' must be 6 finite numbers, got {value!r}"
        )
    return arr


def resolve_goal(problem: Any, robot: RobotModel, start_q: np.ndarray) -> np.ndarray:
    """The goal configuration (6,) rad. Accepts a :class:`gompst.experiments.problems.Problem`
    (``goal`` a ``JointGoal`` or a ``PoseGoal``) or a mapping with ``goal_q`` / ``goal_pose``
    (pinocchio ``SE3``). A pose goal is solved by IK with the rotation about the suction axis
    free (unless the goal says otherwise), seeded at its ``q_seed`` or else ``start_q``.
    Raises :class:`PlanInputError` when the goal is malformed, outside the joint limits or out of
    reach."""
    goal = _problem_attr(problem, "goal")
    goal_q = getattr(goal, "q", None) if goal is not None else _problem_attr(problem, "goal_q")
    if goal_q is not None:
        goal_q = _vector6(goal_q, "goal.q")
        if not robot.within_position_limits(goal_q):
            raise PlanInputError(f"problem field 'goal.q' {goal_q} violates the joint limits")
        return goal_q
    if goal is not None and hasattr(goal, "pose"):
        pose, seed, free = goal.pose, goal.q_seed, bool(goal.free_axis_rotation)
    else:
        pose, seed, free = _problem_attr(problem, "goal_pose"), None, True
    if pose is None:
        raise PlanInputError("problem has no goal (neither a joint goal nor a tool pose)")
    import pinocchio as pin

    from gompst.robot.ik import solve_ik

    if not isinstance(pose, pin.SE3):
        raise PlanInputError(
            f"problem field 'goal': pose must be a pinocchio.SE3, got {type(pose)}"
        )
    seed = start_q if seed is None else _vector6(seed, "goal.q_seed")
    res = solve_ik(robot, pose, seed, free_axis_rotation=free, rng=np.random.default_rng(0))
    if not res.ok:
        p = np.round(pose.translation, 4).tolist()
        raise PlanInputError(
            f"problem field 'goal': tool pose at {p} m is out of reach ({res.status.value}: "
            f"position error {res.position_error_m:.3g} m, rotation error "
            f"{res.rotation_error_rad:.3g} rad)"
        )
    return res.q


def _line_guess(start_q: np.ndarray, goal_q: np.ndarray, horizon: int, n: int, dt: float):
    """(n, 18) minimum-jerk (quintic) joint-space straight line over ``horizon`` steps."""
    t = np.clip(np.arange(n) / horizon, 0.0, 1.0)
    T = horizon * dt
    s = 10 * t**3 - 15 * t**4 + 6 * t**5
    sd = (30 * t**2 - 60 * t**3 + 30 * t**4) / T
    sdd = (60 * t - 180 * t**2 + 120 * t**3) / T**2
    d = goal_q - start_q
    x = np.zeros((n, 18))
    x[:, 0:6] = start_q + s[:, None] * d
    x[:, 6:12] = sd[:, None] * d
    x[:, 12:18] = sdd[:, None] * d
    return x


def _capacity(horizon: int, block: int) -> int:
    return block * math.ceil((horizon + 1) / block)


def _infeasible(reason: str, t0: float, **kw: Any) -> PlanResult:
    return PlanResult(
        status=PlanStatus.INFEASIBLE,
        trajectory=None,
        motion_time_s=None,
        compute_time_s=time.perf_counter() - t0,
        iterations=kw.pop("iterations", 0),
        qp_solves=kw.pop("qp_solves", 0),
        worst_violation=kw.pop("worst_violation", float("inf")),
        reason=reason,
        **kw,
    )


def _block_spec(request: PlanRequest, params: Any) -> BlockSpec | None:
    """The held block: the problem's footprint/density (or the ``object`` config group) at the
    request's mass (``object.default_mass_kg`` when the request has none)."""
    from omegaconf import OmegaConf

    obj = OmegaConf.select(params, "object") if OmegaConf.is_config(params) else None
    mass = request.mass_kg
    if mass is None and obj is not None:
        mass = obj.get("default_mass_kg")
    if mass is None:
        return None
    if hasattr(request.problem, "block"):
        return request.problem.block(float(mass))
    if obj is None:
        return None
    return BlockSpec.steel(float(mass), tuple(obj["footprint_m"]), float(obj["density_kg_m3"]))


def build_collision(problem: Any, robot: RobotModel, block: BlockSpec | None, settings):
    """The collision constraint of the problem's obstacles (None when there are none, or when
    none is within reach of the arm: the collision model then has no pairs)."""
    obstacles = _problem_attr(problem, "obstacles") or []
    if not obstacles:
        return None
    from gompst.constraints.collision import CollisionConstraint
    from gompst.robot.collision import CollisionModel

    model = CollisionModel.build(robot, block, list(obstacles))
    if not model.pair_names:  # every obstacle out of reach: nothing to keep a distance from
        return None
    return CollisionConstraint(model, settings.collision_margin_m, settings.pairs_per_waypoint)


def plan(
    request: PlanRequest,
    robot: RobotModel,
    params: Any = None,
    *,
    cache: QPCache | None = None,
    settings: PlannerSettings | None = None,
    extra_constraints: Sequence[TrajectoryConstraint] = (),
) -> PlanResult:
    """Time-optimal plan for ``request`` (see the module docstring).

    ``params``: composed config (``planner``, ``object``, ``gripper`` groups are read); ``cache``:
    compiled QPs to reuse (a fresh one if None); ``extra_constraints``: additional
    :class:`TrajectoryConstraint` rows (e.g. user constraints). Raises :class:`PlanInputError`.
    """
    t0 = time.perf_counter()
    settings = settings or PlannerSettings.from_config(params)
    cache = cache if cache is not None else QPCache()
    if request.planner not in PRESETS:
        raise PlanInputError(
            f"planner '{request.planner}' unknown (choose from {', '.join(PRESETS)})"
        )
    dt = float(request.t_step_s if request.t_step_s is not None else settings.t_step_s)
    period = robot.control_period_s
    if not (dt > 0 and abs(dt / period - round(dt / period)) < 1e-6):
        raise PlanInputError(f"t_step_s={dt} must be a positive multiple of {period} s")
    start_q = _problem_attr(request.problem, "start_q")
    if start_q is None:
        raise PlanInputError("problem has no 'start_q'")
    start_q = _vector6(start_q, "start_q")
    if not robot.within_position_limits(start_q):
        raise PlanInputError(
            f"problem field 'start_q' {np.round(start_q, 4)} violates the joint limits "
            f"[{np.round(robot.q_min, 3)}, {np.round(robot.q_max, 3)}]"
        )
    goal_q = resolve_goal(request.problem, robot, start_q)

    datasheet = None
    if request.planner.startswith("gompfit") and request.model_path is None and params is not None:
        from gompst.constraints.multimodal_model import SuctionDatasheet

        datasheet = SuctionDatasheet.from_config(params.gripper, params.object)
    try:
        suction = suction_constraint(
            request.planner,
            robot,
            mass_kg=request.mass_kg,
            model_path=request.model_path,
            d_safe=request.d_safe,
            t_step_s=dt,
            datasheet=datasheet,
        )
    except PresetError as exc:
        raise PlanInputError(str(exc)) from exc
    block = _block_spec(request, params)
    collision = build_collision(request.problem, robot, block, settings)
    constraints: list[TrajectoryConstraint] = []
    if collision is not None:
        constraints.append(collision)
    if suction is not None:
        constraints.append(suction)
    constraints.extend(extra_constraints)
    suction_checks = [c for c in constraints if c is not collision]

    # Endpoints must be admissible on their own: at rest for as long as one likes.
    for which, q_end in (("start", start_q), ("goal", goal_q)):
        rest = np.concatenate([q_end, np.zeros(12)])[None, :]
        for c in constraints:
            cv = c.values(rest[:, 0:6].copy(), rest[:, 6:12].copy(), rest[:, 12:18].copy())
            bad = cv.value - cv.upper
            if np.any(bad > 1e-9):
                k = int(np.argmax(bad))
                label = cv.labels[k] if cv.labels else f"row {k}"
                return _infeasible(
                    f"{which} violates constraint '{c.name}' at rest ({label}: "
                    f"{cv.value[k]:.4g} > {cv.upper[k]:.4g})",
                    t0,
                    worst_violation=float(bad[k]),
                )

    limits = LinearLimits(robot.q_min, robot.q_max, robot.qd_max, robot.qdd_max, robot.qddd_max, dt)
    t_ruckig = ruckig_time_optimal(start_q, goal_q, robot.qd_max, robot.qdd_max, robot.qddd_max)
    h0 = max(1, math.ceil(t_ruckig / dt - 1e-9))
    h_max = max(h0, int(settings.max_motion_time_s / dt))
    trust_scale = default_trust_scale(robot.qd_max, robot.qdd_max)
    stats = {"iterations": 0, "qp_solves": 0, "compile_s": 0.0, "linearise_s": 0.0, "qp_s": 0.0}
    state: dict[str, Any] = {"qp": None}
    new_qps: list = []
    used_qps: dict[int, Any] = {}  # the cached QPs this plan has used, by id (kept alive)
    cols = [constraint_columns(c) for c in constraints]
    linear_ok = {"min": h_max + 1}  # smallest horizon proven feasible for the linear part

    def capacity_for(horizon: int) -> int:
        """Waypoints of the compiled QP that serves ``horizon``: the smallest multiple of
        ``capacity_block`` that holds the ``H + 1`` waypoints (1: exactly ``H + 1``). Waypoints
        past ``H`` are pinned to the goal and only cost solve time, so the block trades solve
        time (small blocks) against compiled problems per search (large blocks)."""
        return _capacity(horizon, settings.capacity_block)

    def qp_for(horizon: int):
        qp = state["qp"]
        n = capacity_for(horizon)
        if qp is not None and qp.n == n:
            return qp
        probe = _line_guess(start_q, goal_q, min(horizon, n - 1), n, dt)
        values = [c.values(probe[:, 0:6], probe[:, 6:12], probe[:, 12:18]) for c in constraints]
        groups = tuple(
            GroupStructure(c.name, np.asarray(v.index), cc)
            for c, v, cc in zip(constraints, values, cols, strict=True)
        )
        qp = get_qp(QPStructure(n, groups, settings.solver))
        state["qp"] = qp
        return qp

    def get_qp(structure: QPStructure):
        before = cache.compiles
        qp = cache.get(structure)
        qp.solver_options = settings.solver_options
        if cache.compiles != before:
            new_qps.append(qp)  # compiled during this plan: its compile time is ours
        if id(qp) not in used_qps:
            # A solver updated in place keeps the scaling of the first QP it saw, possibly one of
            # another problem: start this plan's first solve fresh, so that the answer depends on
            # the request alone, not on what the cache served before (~1.4 ms per structure).
            used_qps[id(qp)] = qp
            qp.reset_solver()
        return qp

    def add_stats(res: SQPResult) -> None:
        stats["iterations"] += res.iterations
        stats["qp_solves"] += res.qp_solves
        stats["linearise_s"] += res.timings.get("linearise_s", 0.0)
        stats["qp_s"] += res.timings.get("qp_s", 0.0)

    def solve_linear(horizon: int, n: int):
        """The group-free QP (J-GOMP in free space: limits, jerk, dynamics, rest to rest) at
        ``horizon`` in the ``n``-waypoint problem, counted in the plan's statistics."""
        lin = get_qp(QPStructure(n, (), settings.solver))
        lin.set_problem(limits, start_q, goal_q, horizon)
        lin.set_iterate(np.zeros((n, 18)), np.full((n, 18), 1e4), 0.0, [])
        sol = lin.solve()
        stats["qp_solves"] += 1
        stats["qp_s"] += sol.solve_time_s
        return sol

    def jgomp_reference(horizon: int) -> np.ndarray | None:
        """(n, 18) the J-GOMP trajectory (limits + collision, no suction rows) at ``horizon``,
        or None if the linear QP or the collision SQP fails there."""
        n = capacity_for(horizon)
        sol = solve_linear(horizon, n)
        if not sol.ok:
            return None
        linear_ok["min"] = min(linear_ok["min"], horizon)
        if collision is None:
            return sol.x
        probe = _line_guess(start_q, goal_q, horizon, n, dt)
        cv = collision.values(probe[:, 0:6], probe[:, 6:12], probe[:, 12:18])
        cgroup = GroupStructure(collision.name, np.asarray(cv.index), cols[0])
        cqp = get_qp(QPStructure(n, (cgroup,), settings.solver))
        cqp.set_problem(limits, start_q, goal_q, horizon)
        pre = run_sqp(cqp, [collision], sol.x, trust_scale, settings.sqp)
        add_stats(pre)
        return pre.x if pre.feasible else None

    def scaled_estimate(ref: np.ndarray, h_ref: int) -> int | None:
        """Smallest ``H ≥ h_ref`` at which the uniformly time-scaled ``ref`` (same path; speeds
        × k, accelerations × k², k = h_ref / H) satisfies every suction row — network
        evaluations only, no QP. Gallop then bisect (the rows are assumed monotone in the
        slow-down); None if even ``h_max`` fails."""

        def ok(h: int) -> bool:
            return suction_ok(interpolate_warm_start(ref, h_ref, h, h + 1), h)

        if ok(h_ref):
            return h_ref
        lo, step = h_ref, 1
        while True:
            hi = min(h_max, lo + step)
            if ok(hi):
                break
            if hi >= h_max:
                return None
            lo, step = hi, 2 * step
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if ok(mid):
                hi = mid
            else:
                lo = mid
        return hi

    def suction_ok(x: np.ndarray, horizon: int) -> bool:
        """Whether waypoints ``0..horizon`` of ``x`` (≥ horizon + 1, 18) satisfy every suction
        row (evaluation only, no QP)."""
        q, qd, qdd = (np.ascontiguousarray(x[: horizon + 1, k : k + 6]) for k in (0, 6, 12))
        for c in suction_checks:
            cv = c.values(q, qd, qdd)
            if np.any(cv.value - cv.upper > 0.0):
                return False
        return True

    def min_acceleration_estimate(lo: int, hi: int) -> int:
        """Smallest ``H`` in ``(lo, hi]`` whose minimum-acceleration motion (the linear QP alone,
        no obstacles) satisfies the suction rows, by bisection (``hi`` if none below it)."""
        n = capacity_for(hi)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            sol = solve_linear(mid, n)
            if sol.ok and suction_ok(sol.x, mid):
                hi = mid
            else:
                lo = mid
        return hi

    def solve_at(horizon: int, warm_x: np.ndarray | None, warm_h: int | None) -> SQPResult:
        qp = qp_for(horizon)
        n = qp.n
        x0 = None
        seed = state.get("seed")
        if warm_x is None and seed is not None and horizon >= seed[2]:
            # no feasible horizon yet: start from the time-scaled J-GOMP reference instead of cold
            warm_x, warm_h = seed[0], seed[1]
        if constraints and (warm_x is None or horizon < linear_ok["min"]):
            # The linear part alone (J-GOMP in free space) in the cheaper group-free QP: proves a
            # too-short horizon infeasible in one small solve, and gives a cold start a
            # dynamically consistent, minimum-acceleration initial trajectory.
            sol = solve_linear(horizon, n)
            if not sol.ok:
                status = "linear_infeasible" if "infeasible" in sol.status else "qp_failure"
                log.info("H=%d: %s (linear QP: %s)", horizon, status, sol.status)
                return SQPResult(status, None, float("inf"), 0, 1, f"linear QP: {sol.status}")
            linear_ok["min"] = min(linear_ok["min"], horizon)
            if warm_x is None:
                x0 = sol.x
        if x0 is not None and collision is not None and len(constraints) > 1:
            # Cold start with suction rows: first clear the obstacles with collision rows only
            # (J-GOMP, cheap and quick); the suction-limited SQP then starts collision-free
            # instead of having to drag the arm out of a wall in small trust-region steps.
            cqp = get_qp(QPStructure(n, (qp.structure.groups[0],), settings.solver))
            cqp.set_problem(limits, start_q, goal_q, horizon)
            pre = run_sqp(cqp, [collision], x0, trust_scale, settings.sqp)
            add_stats(pre)
            if pre.feasible:
                x0 = pre.x
        qp.set_problem(limits, start_q, goal_q, horizon)
        if x0 is None:
            if warm_x is None:
                x0 = _line_guess(start_q, goal_q, horizon, n, dt)
            else:
                x0 = interpolate_warm_start(warm_x, warm_h, horizon, n)
        sqp_settings = settings.sqp
        if warm_x is None:
            sqp_settings = replace(sqp_settings, max_iterations=sqp_settings.cold_max_iterations)
        res = run_sqp(qp, constraints, x0, trust_scale, sqp_settings)
        if res.status == "qp_failure" and warm_x is not None:
            # numerical trouble from the interpolated warm start: retry from the straight line
            retry = run_sqp(
                qp,
                constraints,
                _line_guess(start_q, goal_q, horizon, n, dt),
                trust_scale,
                settings.sqp,
            )
            retry.qp_solves += res.qp_solves
            retry.iterations += res.iterations
            for key, value in res.timings.items():
                retry.timings[key] = retry.timings.get(key, 0.0) + value
            res = retry
        add_stats(res)
        log.info("H=%d: %s (%d QPs) %s", horizon, res.status, res.qp_solves, res.reason)
        if res.feasible:
            state["seed"] = None  # the reference only stands in for a missing feasible solution
        return res

    # Floor: the discrete J-GOMP motion (which has no obstacles or suction rows to slow it) was
    # never measured faster than Ruckig's continuous time-optimal one (test_qp_sqp); horizons 3
    # steps below are not tried (the accelerations may jump by j_max·dt at a step, so this is a
    # measured, not a proven, bound — hence the slack).
    h_floor = max(0, h0 - 3)
    h_start = h0
    if suction_checks and settings.reference_start and not settings.scaled_estimate:
        # Constrained presets: the J-GOMP motion at H_0 (the cheap group-free QP + the
        # collision-only SQP) is what a cold start at H_0 would begin from anyway. At H_0 it is
        # nearly the only motion there is (Ruckig's bound), so if it violates a suction row the
        # search starts one growth step higher, from that motion slowed down, rather than
        # spending a full suction SQP on H_0 first (docs/planner.md).
        # If the collision-only SQP cannot clear the obstacles from a cold start at H_0 (it
        # can stall with the arm through a box), a longer horizon usually can.
        def grown(h: int) -> int:
            return grown_horizon(h, settings.horizon_growth, h_max)

        h_ref = h0
        for _ in range(3):
            ref = jgomp_reference(h_ref)
            if ref is not None:
                h_start = h_ref if suction_ok(ref, h_ref) else grown(h_ref)
                state["seed"] = (ref, h_ref, h_start)
                break
            h_ref = grown(h_ref)
    if suction_checks and settings.scaled_estimate:
        # Constrained presets: start the search where the J-GOMP motion, uniformly slowed down,
        # first satisfies the suction rows (an upper estimate of the answer, usually feasible at
        # once), warm-started from that slowed-down motion; see docs/planner.md.
        for h_ref in range(h0, min(h0 + 3, h_max) + 1):
            ref = jgomp_reference(h_ref)
            if ref is not None:
                h_est = scaled_estimate(ref, h_ref)
                if h_est is not None:
                    h_start = h_est
                    if settings.min_acceleration_estimate:
                        h_start = min_acceleration_estimate(h_ref, h_est)
                    state["seed"] = (ref, h_ref, h_est)
                break
    log.info("horizon search from H=%d (Ruckig estimate %d)", h_start, h0)
    search = search_horizon(
        solve_at,
        h_start,
        h_max,
        settings.horizon_growth,
        h_floor=h_floor,
        gallop=settings.horizon_gallop,
        cold_retries=settings.cold_retries if suction_checks else 0,
        warm_from_failures=settings.warm_from_failures,
    )
    stats["compile_s"] = sum(qp.stats.compile_time_s for qp in new_qps)
    timings = {k: float(v) for k, v in stats.items() if k.endswith("_s")}
    timings["ruckig_time_s"] = t_ruckig
    common = {
        "iterations": stats["iterations"],
        "qp_solves": stats["qp_solves"],
        "tried_horizons": search.tried,
        "timings": timings,
    }
    if search.horizon is None:
        last = max(search.tried) if search.tried else None
        why = (
            f"no feasible horizon up to H={h_max} ({h_max * dt:.2f} s); "
            f"last tried H={last}: {search.tried.get(last, '')}"
        )
        return _infeasible(why, t0, **common)
    h = search.horizon
    x = search.solution.x[: h + 1]
    q, qd, qdd = (np.ascontiguousarray(x[:, s]) for s in (slice(0, 6), slice(6, 12), slice(12, 18)))
    report = check_feasibility(
        q,
        qd,
        qdd,
        dt,
        q_min=robot.q_min,
        q_max=robot.q_max,
        qd_max=robot.qd_max,
        qdd_max=robot.qdd_max,
        qddd_max=robot.qddd_max,
        start_q=start_q,
        goal_q=goal_q,
        collision=collision,
        margin_m=settings.collision_margin_m,
        suction=suction_checks,
    )
    compute = time.perf_counter() - t0
    if not report.feasible:
        return _infeasible(
            f"final check failed at H={h}: {report.reason}",
            t0,
            worst_violation=report.worst_violation,
            report=report,
            horizon=h,
            **common,
        )
    meta = {
        "planner": request.planner,
        "problem": str(_problem_attr(request.problem, "name") or ""),
        "mass_kg": request.mass_kg,
        "d_safe": request.d_safe if request.planner == "gompst" else None,
        "h": getattr(suction, "h", None),
        "model_path": None if request.model_path is None else str(request.model_path),
        "horizon": h,
        "qp_solves": stats["qp_solves"],
        "compute_time_s": compute,
        "ruckig_time_s": t_ruckig,
        "collision_margin_m": settings.collision_margin_m,
        "start_q": start_q.tolist(),
        "goal_q": goal_q.tolist(),
    }
    traj = Trajectory(dt, q, qd, qdd, meta)
    return PlanResult(
        status=PlanStatus.FEASIBLE,
        trajectory=traj,
        motion_time_s=traj.motion_time_s,
        compute_time_s=compute,
        worst_violation=report.worst_violation,
        reason="",
        horizon=h,
        report=report,
        **common,
    )
