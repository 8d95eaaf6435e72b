"""The planner's Python API: ``plan(PlanRequest, robot, settings) -> PlanResult``.

One request goes through four steps:

1. :meth:`PlanRequest.resolve` checks the inputs (preset, mass, ``t_step`` a positive multiple
   of the controller period, start inside the joint limits, goal reachable — a tool-pose goal is
   solved by IK) and fills the defaults; bad input raises :class:`PlanInputError`.
2. A :class:`PlanSession` builds the non-linear constraints: collision (links, gripper and held
   block against the problem's obstacles, margin ``collision_margin_m`` on the interpolated
   setpoint stream sampled every ``collision_check_period_s``) and the preset's suction
   constraint (:mod:`gompst.planner.presets`). A start or goal in collision, or a suction
   constraint already violated at rest, makes the plan infeasible at once (status and reason).
3. Time optimisation: the horizon search (:mod:`gompst.planner.horizon`) over SQP solves
   (:mod:`gompst.planner.sqp`) of compiled QPs (:mod:`gompst.planner.qp`), reused from the
   :class:`~gompst.planner.qp.QPCache` when a problem of the same structure was planned before.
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
    StartChoice,
    interpolate_warm_start,
    reference_start,
    ruckig_horizon,
    ruckig_time_optimal,
    scaled_estimate_start,
    search_horizon,
)
from gompst.planner.presets import (
    ANALYTIC_PRESETS,
    PRESETS,
    UOD_PRESETS,
    ModelSource,
    PresetError,
    suction_constraint,
)
from gompst.planner.qp import GroupStructure, LinearLimits, QPCache, QPStructure, TransportQP
from gompst.planner.settings import PlannerSettings
from gompst.planner.sqp import SQPResult, constraint_columns, default_trust_scale, run_sqp
from gompst.planner.trajectory import Trajectory
from gompst.planner.warmstart import LearnedWarmStart, WarmStartUse
from gompst.problem import JointGoal, Problem
from gompst.robot.model import RobotModel

log = logging.getLogger(__name__)

__all__ = [
    "PlanInputError",
    "PlanRequest",
    "PlanResult",
    "PlanSession",
    "PlanStats",
    "PlanStatus",
    "ResolvedRequest",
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

    ``problem``: start, goal, obstacles and the held block's footprint and density;
    ``planner``: one of :data:`~gompst.planner.presets.PRESETS`; ``mass_kg``: the held block
    (kg; required by the suction presets; for ``jgomp`` only its collision geometry, None: no
    block); ``model_path``: the preset's model file (GOMP-FIT without one: the datasheet model of
    ``robot.gripper`` and the problem's block); ``d_safe``: GOMP-ST threshold in [0, 1)
    (default ``settings.d_safe``); ``t_step_s``: waypoint spacing (s, default
    ``settings.t_step_s``).
    """

    problem: Problem
    planner: str = "jgomp"
    mass_kg: float | None = None
    model_path: Path | str | None = None
    d_safe: float | None = None
    t_step_s: float | None = None

    def validate(self, robot: RobotModel, settings: PlannerSettings) -> None:
        """Check what needs no IK; raises :class:`PlanInputError` naming the field."""
        if not isinstance(self.problem, Problem):
            raise PlanInputError(
                f"request field 'problem' must be a gompst.problem.Problem, got "
                f"{type(self.problem).__name__}"
            )
        if self.planner not in PRESETS:
            raise PlanInputError(
                f"planner '{self.planner}' unknown (choose from {', '.join(PRESETS)})"
            )
        if self.mass_kg is not None and not self.mass_kg > 0:
            raise PlanInputError(f"request field 'mass_kg' must be > 0 kg, got {self.mass_kg}")
        dt = self._t_step(settings)
        period = robot.control_period_s
        if not (dt > 0 and abs(dt / period - round(dt / period)) < 1e-6):
            raise PlanInputError(f"t_step_s={dt} must be a positive multiple of {period} s")
        check = settings.collision_check_period_s
        if check is not None and abs(dt / check - round(dt / check)) > 1e-6:
            raise PlanInputError(
                f"t_step_s={dt} must be a multiple of planner.collision_check_period_s={check} s "
                "(the setpoint stream the collision margin is kept on)"
            )
        start_q = _vector6(self.problem.start_q, "start_q")
        if not robot.within_position_limits(start_q):
            raise PlanInputError(
                f"problem field 'start_q' {np.round(start_q, 4)} violates the joint limits "
                f"[{np.round(robot.q_min, 3)}, {np.round(robot.q_max, 3)}]"
            )

    def resolve(self, robot: RobotModel, settings: PlannerSettings) -> ResolvedRequest:
        """:meth:`validate`, then the defaults filled in and the goal configuration solved (a
        pose goal by IK, seeded at its ``q_seed`` or else the start). Raises
        :class:`PlanInputError` (malformed, outside the joint limits or out of reach)."""
        from gompst.robot.ik import UnreachablePose

        self.validate(robot, settings)
        goal = self.problem.goal
        if isinstance(goal, JointGoal):
            goal_q = _vector6(goal.q, "goal.q")
            if not robot.within_position_limits(goal_q):
                raise PlanInputError(f"problem field 'goal.q' {goal_q} violates the joint limits")
        else:
            try:
                goal_q = self.problem.goal_q(robot)
            except UnreachablePose as exc:
                raise PlanInputError(
                    f"problem field 'goal': tool pose out of reach: {exc}"
                ) from None
        d_safe = self.d_safe
        if self.planner == "gompst" and d_safe is None:
            d_safe = settings.d_safe
        return ResolvedRequest(
            request=replace(self, d_safe=d_safe, t_step_s=self._t_step(settings)),
            start_q=_vector6(self.problem.start_q, "start_q"),
            goal_q=goal_q,
        )

    def _t_step(self, settings: PlannerSettings) -> float:
        return float(self.t_step_s if self.t_step_s is not None else settings.t_step_s)


@dataclass(frozen=True)
class ResolvedRequest:
    """A checked request with its defaults filled in (``request.t_step_s`` and, for GOMP-ST,
    ``request.d_safe`` set) and its end configurations ``start_q``, ``goal_q`` (6,) rad."""

    request: PlanRequest
    start_q: np.ndarray
    goal_q: np.ndarray

    @property
    def t_step_s(self) -> float:
        return float(self.request.t_step_s)  # type: ignore[arg-type]


@dataclass
class PlanResult:
    """Typed outcome. ``trajectory`` is None when infeasible; times in s; ``worst_violation`` in
    the units of the worst check (see ``report``); ``tried_horizons`` maps each horizon tried to
    its SQP status; ``timings`` holds ``compile_s``, ``linearise_s``, ``qp_s`` and
    ``ruckig_time_s`` (s); ``warm_start``: whether a learned warm start was used (None: none
    given)."""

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
    warm_start: WarmStartUse | None = None

    @property
    def feasible(self) -> bool:
        return self.status is PlanStatus.FEASIBLE


@dataclass
class PlanStats:
    """Work of one plan: SQP iterations, QP solves, and the time spent linearising the
    constraints and in the QP solver (s)."""

    iterations: int = 0
    qp_solves: int = 0
    linearise_s: float = 0.0
    qp_s: float = 0.0

    def add_sqp(self, res: SQPResult) -> None:
        self.iterations += res.iterations
        self.qp_solves += res.qp_solves
        self.linearise_s += res.timings.get("linearise_s", 0.0)
        self.qp_s += res.timings.get("qp_s", 0.0)

    def add_qp(self, solve_time_s: float) -> None:
        self.qp_solves += 1
        self.qp_s += solve_time_s


def plan(
    request: PlanRequest,
    robot: RobotModel,
    settings: PlannerSettings,
    *,
    cache: QPCache | None = None,
    extra_constraints: Sequence[TrajectoryConstraint] = (),
    models: ModelSource | None = None,
    warm_start: LearnedWarmStart | None = None,
) -> PlanResult:
    """Time-optimal plan for ``request`` (see the module docstring).

    ``settings``: the ``planner`` config group (``gompst.config.settings(params, "planner",
    PlannerSettings)``); ``cache``: compiled QPs to reuse across plans (a fresh one if None);
    ``models``: where the suction model files are read (e.g. a
    :class:`gompst.planner.models.ModelCache`; None: from disk);
    ``extra_constraints``: additional :class:`TrajectoryConstraint` rows (e.g. user constraints;
    not used by the ``uod-toppra*`` presets, which plan by :mod:`gompst.planner.uod_toppra`);
    ``warm_start``: a learned warm start (:mod:`gompst.planner.warmstart`), used where it applies.
    Raises :class:`PlanInputError` for bad input; an infeasible problem is a result, not an
    error.
    """
    if request.planner in UOD_PRESETS:
        # loads toppra: a one-off import, not planning time (as the QP stack's import is not)
        from gompst.planner.uod_toppra import plan_uod

        t0 = time.perf_counter()
        return plan_uod(request.resolve(robot, settings), robot, settings, t0, models)
    t0 = time.perf_counter()
    resolved = request.resolve(robot, settings)
    # `is None`, not `or`: an empty QPCache is falsy (it has __len__) and must be used, not
    # silently replaced by a fresh one that the caller never sees fill up
    cache = QPCache() if cache is None else cache
    session = PlanSession(
        resolved, robot, settings, cache, extra_constraints, models=models, warm_start=warm_start
    )
    return session.run(t0)


def preset_suction_constraint(
    request: PlanRequest,
    robot: RobotModel,
    t_step_s: float,
    models: ModelSource | None = None,
) -> TrajectoryConstraint | None:
    """The request's suction constraint (:func:`gompst.planner.presets.suction_constraint`;
    an analytic preset without a model file uses the datasheet of ``robot.gripper`` and the
    problem's block; model files read through ``models`` if given). Raises
    :class:`PlanInputError` for bad preset inputs."""
    datasheet = None
    if request.planner in ANALYTIC_PRESETS and request.model_path is None:
        from gompst.constraints.multimodal_model import SuctionDatasheet

        datasheet = SuctionDatasheet.from_gripper(
            robot.gripper, request.problem.footprint_m, request.problem.density_kg_m3
        )
    try:
        return suction_constraint(
            request.planner,
            robot,
            mass_kg=request.mass_kg,
            model_path=request.model_path,
            d_safe=request.d_safe,
            t_step_s=t_step_s,
            datasheet=datasheet,
            models=models,
        )
    except PresetError as exc:
        raise PlanInputError(str(exc)) from exc


def collision_constraint(
    problem: Problem,
    robot: RobotModel,
    mass_kg: float | None,
    settings: PlannerSettings,
    t_step_s: float,
):
    """The collision rows of the problem's obstacles, with the block of ``mass_kg`` held, for
    waypoints ``t_step_s`` apart, kept on the setpoint stream every
    ``settings.collision_check_period_s`` (None when there are no obstacles, or when none is
    within reach of the arm: the collision model then has no pairs)."""
    if not problem.obstacles:
        return None
    from gompst.constraints.collision import CollisionConstraint

    model = problem.collision_model(robot, mass_kg)
    if not model.pair_names:  # every obstacle out of reach: nothing to keep a distance from
        return None
    return CollisionConstraint(
        model,
        settings.collision_margin_m,
        settings.pairs_per_waypoint,
        t_step_s=t_step_s,
        stream_period_s=settings.collision_check_period_s,
    )


def check_plan(
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    t_step_s: float,
    robot: RobotModel,
    settings: PlannerSettings,
    start_q: np.ndarray,
    goal_q: np.ndarray,
    collision=None,
    suction: Sequence[TrajectoryConstraint] = (),
) -> FeasibilityReport:
    """The independent check of a planned trajectory (H+1, 6) against ``robot``'s limits, the
    start and goal, ``collision`` on the setpoint stream (``settings``' margin and
    ``collision_check_period_s``) and ``suction``: what every planner's answer must pass."""
    return check_feasibility(
        q,
        qd,
        qdd,
        t_step_s,
        q_min=robot.q_min,
        q_max=robot.q_max,
        qd_max=robot.qd_max,
        qdd_max=robot.qdd_max,
        qddd_max=robot.qddd_max,
        start_q=start_q,
        goal_q=goal_q,
        collision=collision,
        margin_m=settings.collision_margin_m,
        stream_period_s=settings.collision_check_period_s,
        suction=suction,
    )


def rest_violation(
    constraints: Sequence[TrajectoryConstraint], start_q: np.ndarray, goal_q: np.ndarray
) -> tuple[str, float] | None:
    """The first of ``constraints`` the start or the goal (6,) violates at rest: (reason,
    excess), or None."""
    for which, q_end in (("start", start_q), ("goal", goal_q)):
        rest = np.concatenate([q_end, np.zeros(12)])[None, :]
        for c in constraints:
            cv = c.values(rest[:, 0:6].copy(), rest[:, 6:12].copy(), rest[:, 12:18].copy())
            bad = cv.value - cv.upper
            if np.any(bad > 1e-9):
                k = int(np.argmax(bad))
                label = cv.labels[k] if cv.labels else f"row {k}"
                reason = (
                    f"{which} violates constraint '{c.name}' at rest ({label}: "
                    f"{cv.value[k]:.4g} > {cv.upper[k]:.4g})"
                )
                return reason, float(bad[k])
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


class PlanSession:
    """The state of one plan: its constraints, limits, the QPs it uses and its statistics.

    Built from a :class:`ResolvedRequest`; :meth:`run` plans once (a session is not reused). The
    QP ``cache`` is shared across sessions; every QP a session takes from it starts its first
    solve with a fresh solver, so the answer depends on the request alone (and on the
    ``warm_start`` network, when one is given and applies). ``models``: where the suction model
    file is read (:func:`preset_suction_constraint`).
    """

    def __init__(
        self,
        resolved: ResolvedRequest,
        robot: RobotModel,
        settings: PlannerSettings,
        cache: QPCache,
        extra_constraints: Sequence[TrajectoryConstraint] = (),
        *,
        models: ModelSource | None = None,
        warm_start: LearnedWarmStart | None = None,
    ) -> None:
        self.resolved = resolved
        self.models = models
        self.request = resolved.request
        self.robot = robot
        self.settings = settings
        self.cache = cache
        self.start_q = resolved.start_q
        self.goal_q = resolved.goal_q
        self.dt = resolved.t_step_s
        self.suction = self._suction_constraint()
        self.collision = self._collision_constraint()
        constraints: list[TrajectoryConstraint] = []
        if self.collision is not None:
            constraints.append(self.collision)
        if self.suction is not None:
            constraints.append(self.suction)
        constraints.extend(extra_constraints)
        self.constraints = constraints
        self.suction_checks = [c for c in constraints if c is not self.collision]
        self.columns = [constraint_columns(c) for c in constraints]
        self.limits = LinearLimits(
            robot.q_min, robot.q_max, robot.qd_max, robot.qdd_max, robot.qddd_max, self.dt
        )
        self.t_ruckig = ruckig_time_optimal(
            self.start_q, self.goal_q, robot.qd_max, robot.qdd_max, robot.qddd_max
        )
        self.h0 = ruckig_horizon(self.t_ruckig, self.dt)
        self.h_max = max(self.h0, int(settings.max_motion_time_s / self.dt))
        self.trust_scale = default_trust_scale(robot.qd_max, robot.qdd_max)
        self.stats = PlanStats()
        self._qp: TransportQP | None = None  # the QP of the horizon solved last
        self._new_qps: list[TransportQP] = []  # compiled during this plan: their compile time
        self._used_qps: dict[int, TransportQP] = {}  # taken from the cache, by id (kept alive)
        self._linear_ok = self.h_max + 1  # smallest horizon proven feasible for the linear part
        self._seed: tuple[np.ndarray, int, int] | None = None  # StartChoice.seed, until a success
        self.warm_start = warm_start
        self.warm_use: WarmStartUse | None = None  # set by start() when a warm start is given

    # ------------------------------------------------------------------ constraints
    def _suction_constraint(self) -> TrajectoryConstraint | None:
        return preset_suction_constraint(self.request, self.robot, self.dt, self.models)

    def _collision_constraint(self):
        return collision_constraint(
            self.request.problem, self.robot, self.request.mass_kg, self.settings, self.dt
        )

    def rest_violation(self) -> tuple[str, float] | None:
        """The first constraint the start or the goal violates at rest (reason, excess), or None:
        the endpoints must be admissible on their own, at rest for as long as one likes."""
        return rest_violation(self.constraints, self.start_q, self.goal_q)

    def suction_ok(self, x: np.ndarray, horizon: int) -> bool:
        """Whether waypoints ``0..horizon`` of ``x`` (≥ horizon + 1, 18) satisfy every suction
        row (evaluation only, no QP)."""
        q, qd, qdd = (np.ascontiguousarray(x[: horizon + 1, k : k + 6]) for k in (0, 6, 12))
        for c in self.suction_checks:
            cv = c.values(q, qd, qdd)
            if np.any(cv.value - cv.upper > 0.0):
                return False
        return True

    # ------------------------------------------------------------------ QPs
    def capacity_for(self, horizon: int) -> int:
        """Waypoints of the compiled QP that serves ``horizon``: the smallest multiple of
        ``capacity_block`` that holds the ``H + 1`` waypoints (1: exactly ``H + 1``). Waypoints
        past ``H`` are pinned to the goal and only cost solve time, so the block trades solve
        time (small blocks) against compiled problems per search (large blocks)."""
        return _capacity(horizon, self.settings.capacity_block)

    def qp_for(self, horizon: int) -> TransportQP:
        """The QP with every constraint group that serves ``horizon`` (the last one if it fits)."""
        qp = self._qp
        n = self.capacity_for(horizon)
        if qp is not None and qp.n == n:
            return qp
        probe = _line_guess(self.start_q, self.goal_q, min(horizon, n - 1), n, self.dt)
        values = [
            c.values(probe[:, 0:6], probe[:, 6:12], probe[:, 12:18]) for c in self.constraints
        ]
        groups = tuple(
            GroupStructure(c.name, np.asarray(v.index), cc)
            for c, v, cc in zip(self.constraints, values, self.columns, strict=True)
        )
        qp = self.get_qp(QPStructure(n, groups, self.settings.solver))
        self._qp = qp
        return qp

    def get_qp(self, structure: QPStructure) -> TransportQP:
        """The cached QP of ``structure`` (compiled if new), with this plan's solver options."""
        before = self.cache.compiles
        qp = self.cache.get(structure)
        qp.solver_options = self.settings.solver_options
        if self.cache.compiles != before:
            self._new_qps.append(qp)
        if id(qp) not in self._used_qps:
            # A solver updated in place keeps the scaling of the first QP it saw, possibly one of
            # another problem: start this plan's first solve fresh, so that the answer depends on
            # the request alone, not on what the cache served before (cost: docs/planner.md).
            self._used_qps[id(qp)] = qp
            qp.reset_solver()
        return qp

    def solve_linear(self, horizon: int, n: int):
        """The group-free QP (J-GOMP in free space: limits, jerk, dynamics, rest to rest) at
        ``horizon`` in the ``n``-waypoint problem, counted in the plan's statistics."""
        lin = self.get_qp(QPStructure(n, (), self.settings.solver))
        lin.set_problem(self.limits, self.start_q, self.goal_q, horizon)
        lin.set_iterate(np.zeros((n, 18)), np.full((n, 18), 1e4), 0.0, [])
        sol = lin.solve()
        self.stats.add_qp(sol.solve_time_s)
        return sol

    def clear_obstacles(self, x0: np.ndarray, horizon: int, group: GroupStructure) -> SQPResult:
        """The collision-only SQP (J-GOMP) at ``horizon`` from ``x0``; ``group`` the collision
        rows' structure."""
        n = x0.shape[0]
        cqp = self.get_qp(QPStructure(n, (group,), self.settings.solver))
        cqp.set_problem(self.limits, self.start_q, self.goal_q, horizon)
        pre = run_sqp(cqp, [self.collision], x0, self.trust_scale, self.settings.sqp)
        self.stats.add_sqp(pre)
        return pre

    # ------------------------------------------------------------------ the start horizon
    def jgomp_reference(self, horizon: int) -> np.ndarray | None:
        """(n, 18) the J-GOMP trajectory (limits + collision, no suction rows) at ``horizon``,
        or None if the linear QP or the collision SQP fails there."""
        n = self.capacity_for(horizon)
        sol = self.solve_linear(horizon, n)
        if not sol.ok:
            return None
        self._linear_ok = min(self._linear_ok, horizon)
        if self.collision is None:
            return sol.x
        probe = _line_guess(self.start_q, self.goal_q, horizon, n, self.dt)
        cv = self.collision.values(probe[:, 0:6], probe[:, 6:12], probe[:, 12:18])
        group = GroupStructure(self.collision.name, np.asarray(cv.index), self.columns[0])
        pre = self.clear_obstacles(sol.x, horizon, group)
        return pre.x if pre.feasible else None

    def min_acceleration_estimate(self, lo: int, hi: int) -> int:
        """Smallest ``H`` in ``(lo, hi]`` whose minimum-acceleration motion (the linear QP alone,
        no obstacles) satisfies the suction rows, by bisection (``hi`` if none below it)."""
        n = self.capacity_for(hi)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            sol = self.solve_linear(mid, n)
            if sol.ok and self.suction_ok(sol.x, mid):
                hi = mid
            else:
                lo = mid
        return hi

    def learned_start(self) -> StartChoice | None:
        """The learned warm start's guess as the search's start (its horizon, seeded with its
        trajectory), or None when no warm start is given or it does not apply (``warm_use``
        says why)."""
        if self.warm_start is None:
            return None
        req = self.request
        reason, index = self.warm_start.not_applicable(
            req.planner, req.model_path, req.problem.obstacles, self.dt
        )
        if reason:
            self.warm_use = WarmStartUse(False, reason)
            log.info("warm start not used: %s", reason)
            return None
        guess = self.warm_start.guess(
            self.start_q,
            self.goal_q,
            float(req.mass_kg),  # type: ignore[arg-type]
            float(req.d_safe),  # type: ignore[arg-type]
            int(index),  # type: ignore[arg-type]
            self.h0,
            self.dt,
            self.h_max,
        )
        self.warm_use = WarmStartUse(True, predicted_horizon=guess.horizon)
        return StartChoice(guess.horizon, (guess.x, guess.horizon, guess.horizon))

    def start(self) -> StartChoice:
        """Where the horizon search starts (:mod:`gompst.planner.horizon`): Ruckig's ``H_0``
        for J-GOMP; for the suction presets the learned warm start's guess where one applies,
        else the J-GOMP reference start, or the opt-in scaled estimate
        (``planner.scaled_estimate``)."""
        s = self.settings
        if not self.suction_checks:
            return StartChoice(self.h0)
        learned = self.learned_start()
        if learned is not None:
            return learned
        if s.scaled_estimate:
            refine = self.min_acceleration_estimate if s.min_acceleration_estimate else None
            return scaled_estimate_start(
                self.h0, self.h_max, self.jgomp_reference, self.suction_ok, refine
            )
        if s.reference_start:
            return reference_start(
                self.h0, self.h_max, s.horizon_growth, self.jgomp_reference, self.suction_ok
            )
        return StartChoice(self.h0)

    # ------------------------------------------------------------------ one horizon
    def solve_at(self, horizon: int, warm_x: np.ndarray | None, warm_h: int | None) -> SQPResult:
        """The SQP with every constraint at ``horizon``, warm-started from ``warm_x`` (a
        trajectory of ``warm_h`` steps, interpolated) or cold (None): the ``solve_at`` of
        :func:`gompst.planner.horizon.search_horizon`."""
        qp = self.qp_for(horizon)
        n = qp.n
        x0 = None
        seed = self._seed
        if warm_x is None and seed is not None and horizon >= seed[2]:
            # no feasible horizon yet: start from the time-scaled J-GOMP reference instead of cold
            warm_x, warm_h = seed[0], seed[1]
        if self.constraints and (warm_x is None or horizon < self._linear_ok):
            # The linear part alone (J-GOMP in free space) in the cheaper group-free QP: proves a
            # too-short horizon infeasible in one small solve, and gives a cold start a
            # dynamically consistent, minimum-acceleration initial trajectory.
            sol = self.solve_linear(horizon, n)
            if not sol.ok:
                status = "linear_infeasible" if "infeasible" in sol.status else "qp_failure"
                log.info("H=%d: %s (linear QP: %s)", horizon, status, sol.status)
                return SQPResult(status, None, float("inf"), 0, 1, f"linear QP: {sol.status}")
            self._linear_ok = min(self._linear_ok, horizon)
            if warm_x is None:
                x0 = sol.x
        if x0 is not None and self.collision is not None and len(self.constraints) > 1:
            # Cold start with suction rows: first clear the obstacles with collision rows only
            # (J-GOMP, cheap and quick); the suction-limited SQP then starts collision-free
            # instead of having to drag the arm out of a wall in small trust-region steps.
            pre = self.clear_obstacles(x0, horizon, qp.structure.groups[0])
            if pre.feasible:
                x0 = pre.x
        qp.set_problem(self.limits, self.start_q, self.goal_q, horizon)
        if x0 is None:
            if warm_x is None:
                x0 = _line_guess(self.start_q, self.goal_q, horizon, n, self.dt)
            else:
                x0 = interpolate_warm_start(warm_x, warm_h, horizon, n)
        sqp = self.settings.sqp
        if warm_x is None:
            sqp = replace(sqp, max_iterations=sqp.cold_max_iterations)
        res = run_sqp(qp, self.constraints, x0, self.trust_scale, sqp)
        if res.status == "qp_failure" and warm_x is not None:
            # numerical trouble from the interpolated warm start: retry from the straight line
            line = _line_guess(self.start_q, self.goal_q, horizon, n, self.dt)
            retry = run_sqp(qp, self.constraints, line, self.trust_scale, self.settings.sqp)
            retry.qp_solves += res.qp_solves
            retry.iterations += res.iterations
            for key, value in res.timings.items():
                retry.timings[key] = retry.timings.get(key, 0.0) + value
            res = retry
        self.stats.add_sqp(res)
        log.info("H=%d: %s (%d QPs) %s", horizon, res.status, res.qp_solves, res.reason)
        if res.feasible:
            self._seed = None  # the reference only stands in for a missing feasible solution
        return res

    # ------------------------------------------------------------------ the plan
    def run(self, t0: float | None = None) -> PlanResult:
        """Plan: the rest check, the horizon search and the final independent check.
        ``t0``: the ``time.perf_counter()`` the compute time counts from (default now)."""
        t0 = time.perf_counter() if t0 is None else t0
        at_rest = self.rest_violation()
        if at_rest is not None:
            return self._infeasible(at_rest[0], t0, worst_violation=at_rest[1])
        # Floor: the discrete J-GOMP motion (which has no obstacles or suction rows to slow it)
        # was never measured faster than Ruckig's continuous time-optimal one (test_qp_sqp);
        # horizons 3 steps below are not tried (the accelerations may jump by j_max·dt at a
        # step, so this is a measured, not a proven, bound — hence the slack).
        h_floor = max(0, self.h0 - 3)
        choice = self.start()
        self._seed = choice.seed
        log.info("horizon search from H=%d (Ruckig estimate %d)", choice.horizon, self.h0)
        s = self.settings
        warm = self.warm_use is not None and self.warm_use.used
        search = search_horizon(
            self.solve_at,
            choice.horizon,
            self.h_max,
            s.horizon_growth,
            h_floor=h_floor,
            # a learned guess lands within a step or two of the answer: descend one at a time
            gallop=s.horizon_gallop and not warm,
            cold_retries=s.cold_retries if self.suction_checks else 0,
            warm_from_failures=s.warm_from_failures,
        )
        common = self._common(search.tried)
        if search.horizon is None:
            last = max(search.tried) if search.tried else None
            why = (
                f"no feasible horizon up to H={self.h_max} ({self.h_max * self.dt:.2f} s); "
                f"last tried H={last}: {search.tried.get(last, '')}"
            )
            return self._infeasible(why, t0, **common)
        h = search.horizon
        x = search.solution.x[: h + 1]
        q, qd, qdd = (np.ascontiguousarray(x[:, k : k + 6]) for k in (0, 6, 12))
        report = self._final_check(q, qd, qdd)
        compute = time.perf_counter() - t0
        if not report.feasible:
            return self._infeasible(
                f"final check failed at H={h}: {report.reason}",
                t0,
                worst_violation=report.worst_violation,
                report=report,
                horizon=h,
                **common,
            )
        traj = Trajectory(self.dt, q, qd, qdd, self._metadata(h, compute))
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

    def _final_check(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> FeasibilityReport:
        return check_plan(
            q,
            qd,
            qdd,
            self.dt,
            self.robot,
            self.settings,
            self.start_q,
            self.goal_q,
            collision=self.collision,
            suction=self.suction_checks,
        )

    def _common(self, tried: dict[int, str]) -> dict[str, Any]:
        """The result fields every outcome of the search shares."""
        stats = self.stats
        timings = {
            "compile_s": float(sum(qp.stats.compile_time_s for qp in self._new_qps)),
            "linearise_s": float(stats.linearise_s),
            "qp_s": float(stats.qp_s),
            "ruckig_time_s": self.t_ruckig,
        }
        return {
            "iterations": stats.iterations,
            "qp_solves": stats.qp_solves,
            "tried_horizons": tried,
            "timings": timings,
            "warm_start": self.warm_use,
        }

    def _metadata(self, horizon: int, compute_time_s: float) -> dict[str, Any]:
        req = self.request
        return {
            "planner": req.planner,
            "problem": req.problem.name,
            "mass_kg": req.mass_kg,
            "d_safe": req.d_safe if req.planner == "gompst" else None,
            "h": getattr(self.suction, "h", None),
            "model_path": None if req.model_path is None else str(req.model_path),
            "horizon": horizon,
            "qp_solves": self.stats.qp_solves,
            "compute_time_s": compute_time_s,
            "ruckig_time_s": self.t_ruckig,
            "collision_margin_m": self.settings.collision_margin_m,
            "collision_check_period_s": self.settings.collision_check_period_s,
            "start_q": self.start_q.tolist(),
            "goal_q": self.goal_q.tolist(),
            **({} if self.warm_use is None else {"warm_start": self.warm_use.to_json()}),
        }

    @staticmethod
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
