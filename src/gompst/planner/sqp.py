"""Trust-region SQP with an ℓ1 exact penalty (TrajOpt-style merit) at a fixed horizon.

Merit of a trajectory ``X`` (N, 18):  ``φ(X) = ½ w Σ‖q̈‖² + μ Σ_rows max(g(X) − upper, 0)``.
Each iteration linearises the non-linear constraint groups at the accepted iterate ``X̄``, solves
the QP of :mod:`gompst.planner.qp` inside the trust box ``|X − X̄| ≤ Δ · scale`` and compares the
*actual* merit decrease with the decrease the QP model predicts (its slacks are the linearised
violations):

- ratio ≥ ``accept_ratio`` → accept; ratio ≥ ``grow_ratio`` → Δ ← min(Δ·grow, Δ_max);
- otherwise backtrack along the step (``backtrack_steps``, e.g. α = ½, ¼): the first point
  ``X̄ + α (X − X̄)`` whose actual decrease is ≥ ``accept_ratio`` × α × predicted (the model
  merit is convex along the step, so α × predicted bounds its decrease there from below) is
  accepted and Δ ← α·Δ; if no fraction passes, reject and Δ ← Δ·shrink;
- when the predicted decrease is negligible, Δ < Δ_min, or the worst violation is *crawling*
  (not below ``stall_ratio`` × its value ``stall_window`` accepted steps ago): if the
  constraints hold we are done, else μ ← μ·``penalty_growth`` — unless ``penalty_max`` is
  reached or the worst violation did not drop below ``stall_ratio`` × its value at the start of
  this penalty level (a local minimum of the violation): then the horizon is infeasible.

Trial points are evaluated lazily (``lazy_trials``): group by group, cheapest first, stopping as
soon as the merit of the groups evaluated so far (a lower bound of the full merit, violations
being ≥ 0) fails the test — the decisions of the full merit, with fewer evaluations.

The QP aims at ``upper − margin`` (``linearisation_margin`` in the row's units, or the group's
entry of ``group_margins``), so that a step lands inside the true bound instead of creeping up to
it; the model merit counts only the slack beyond that margin.

Iteration 0 is a projection: a QP with an (effectively) unbounded trust box
(``projection_trust``; ``projection_trust_retry`` after a numerical failure) from the warm start,
which need not satisfy the dynamics. If that QP is infeasible, the *linear* constraints (limits,
jerk, dynamics, start/goal at rest in ``H`` steps) cannot be met: the horizon is too short —
detected in one QP solve.

With ``stop_when_feasible`` (the horizon search only needs to know whether ``H`` works) the SQP
returns as soon as an accepted iterate satisfies every non-linear constraint, and without any QP
when the warm start already satisfies every constraint, linear ones included. With
``extrapolate_limit`` a violation that falls too slowly to reach the tolerance within the
iteration limit (:func:`hopeless_rate`) ends the horizon as infeasible at once: the verdict the
limit would give. What each rule bought, measured, is in ``docs/planner.md``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from gompst.constraints.base import ConstraintValue, TrajectoryConstraint
from gompst.planner.qp import QDD, TransportQP

log = logging.getLogger(__name__)

__all__ = [
    "SQPResult",
    "SQPSettings",
    "constraint_columns",
    "default_trust_scale",
    "hopeless_rate",
    "run_sqp",
]


@dataclass(frozen=True)
class SQPSettings:
    """Trust-region / penalty parameters (``planner.sqp`` in ``conf/planner/default.yaml``, where
    every value and its reason live). Trust sizes are multiples of ``trust_scale`` (18,) of
    :func:`run_sqp`; violations and margins are in the units of the constraint rows (m, m/s²,
    logit).

    Iterations: ``max_iterations`` (warm start), ``cold_max_iterations`` (a solve without a
    feasible neighbouring horizon; the horizon search retries such a failure warm).
    Trust box: ``trust_initial``, ``trust_min``, ``trust_max``; ``trust_grow`` / ``trust_shrink``
    factors; a step is accepted at actual / predicted decrease ≥ ``accept_ratio`` and grows the
    box at ≥ ``grow_ratio``; ``backtrack_steps`` are the fractions (in (0, 1)) of a rejected step
    tried before the box shrinks; ``improvement_tol`` is the negligible predicted decrease.
    Penalty μ: ``penalty_initial``, × ``penalty_growth`` up to ``penalty_max``.
    Tolerances: ``constraint_tol`` (accepted non-linear violation), ``linear_tol`` (of the linear
    rows when a warm start is checked without a QP); ``linearisation_margin`` (how far inside a
    bound the QP aims) unless ``group_margins`` names the group (each in [0, 1)).
    Projection (iteration 0): trust ``projection_trust``, retried with
    ``projection_trust_retry`` after a numerical failure.
    Stalls: the worst violation must fall below ``stall_ratio`` × its value ``stall_window``
    accepted steps earlier. ``extrapolate_limit``: end a horizon whose violation, falling at its
    rate over ``extrapolate_window`` steps (0: ``stall_window``), would need more than
    ``extrapolate_factor`` × the iterations left (:func:`hopeless_rate`).
    ``stop_when_feasible``: return at the first accepted iterate satisfying every row.
    ``lazy_trials``: evaluate a trial point's groups cheapest first and stop once its merit is
    certain to fail the test (the same decisions; False evaluates every group, for comparison).
    """

    max_iterations: int
    cold_max_iterations: int
    trust_initial: float
    trust_min: float
    trust_max: float
    trust_grow: float
    trust_shrink: float
    accept_ratio: float
    grow_ratio: float
    penalty_initial: float
    penalty_growth: float
    penalty_max: float
    constraint_tol: float
    linear_tol: float
    linearisation_margin: float
    group_margins: dict[str, float]
    improvement_tol: float
    projection_trust: float
    projection_trust_retry: float
    stall_ratio: float
    stall_window: int
    extrapolate_limit: bool
    extrapolate_factor: float
    extrapolate_window: int
    stop_when_feasible: bool
    backtrack_steps: tuple[float, ...]
    lazy_trials: bool

    def __post_init__(self) -> None:
        for name, margin in self.group_margins.items():
            if not 0.0 <= float(margin) < 1.0:
                raise ValueError(f"group_margins['{name}'] must be in [0, 1), got {margin}")
        if any(not 0.0 < a < 1.0 for a in self.backtrack_steps):
            raise ValueError(f"backtrack_steps must lie in (0, 1), got {self.backtrack_steps}")
        if self.extrapolate_window < 0:
            raise ValueError(f"extrapolate_window must be >= 0, got {self.extrapolate_window}")


def default_trust_scale(qd_max: np.ndarray, qdd_max: np.ndarray) -> np.ndarray:
    """(18,) per-component trust-box scale: 1 rad, 1 × q̇_max, 1 × q̈_max."""
    return np.concatenate([np.ones(6), np.asarray(qd_max), np.asarray(qdd_max)])


@dataclass
class SQPResult:
    """Outcome at one horizon. ``x`` (N, 18) the best iterate; ``violation`` its worst excess of a
    non-linear row (units of that row); ``status`` in {feasible, infeasible, linear_infeasible,
    qp_failure}."""

    status: str
    x: np.ndarray | None
    violation: float
    iterations: int
    qp_solves: int
    reason: str = ""
    timings: dict = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        return self.status == "feasible"


def constraint_columns(constraint: TrajectoryConstraint) -> tuple[int, ...]:
    """State columns (of 18) the constraint's rows depend on: its ``jacobian_columns`` attribute
    when it declares one (e.g. collision: q only), else all 18."""
    cols = getattr(constraint, "jacobian_columns", None)
    return tuple(range(18)) if cols is None else tuple(int(c) for c in cols)


def hopeless_rate(
    history: Sequence[float], tol: float, iterations_left: int, window: int, factor: float = 2.0
) -> float | None:
    """The per-step factor by which the worst violation fell over the last ``window`` steps of
    ``history`` (one entry per accepted step) if, continued geometrically, it would need more
    than ``factor`` × ``iterations_left`` to fall to ``tol``; else None (still hopeful, or not
    falling).

    ``factor`` > 1: an SQP speeds up near a solution, so an early rate underestimates its
    progress."""
    if len(history) <= window or history[-1] <= tol:
        return None
    if history[-1 - window] <= 0.0:
        return None
    rate = (history[-1] / history[-1 - window]) ** (1.0 / window)
    if not 0.0 < rate < 1.0:
        return None  # not falling: the crawl / stall rules decide
    needed = np.log(tol / history[-1]) / np.log(rate)
    return float(rate) if needed > factor * iterations_left else None


def _split(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return x[:, 0:6], x[:, 6:12], x[:, 12:18]


def _contiguous_parts(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return tuple(np.ascontiguousarray(part) for part in _split(x))


def _decrease_below(reference: float, needed: float, merit: float) -> bool:
    """Whether going from merit ``reference`` to ``merit`` decreases it by less than ``needed``
    (also for any merit ≥ ``merit``: a lower bound suffices to reject)."""
    return reference - merit < needed


def _ratio_below(reference: float, predicted: float, ratio: float, merit: float) -> bool:
    """Whether the actual / predicted decrease ratio from ``reference`` to ``merit`` is below
    ``ratio`` (``predicted`` > 0; also for any merit ≥ ``merit``), in the SQP's own expression."""
    return (reference - merit) / predicted < ratio


def _violation_sum(values: Sequence[ConstraintValue]) -> float:
    return float(sum(float(np.sum(v.violation)) for v in values))


def _violation_max(values: Sequence[ConstraintValue]) -> float:
    return max((v.worst_violation for v in values), default=0.0)


def _check_finite(values: Sequence[ConstraintValue], names: Sequence[str]) -> None:
    for v, name in zip(values, names, strict=True):
        if not (np.all(np.isfinite(v.value)) and np.all(np.isfinite(v.jacobian))):
            raise FloatingPointError(f"constraint '{name}' returned NaN/inf values or Jacobian")


def run_sqp(
    qp: TransportQP,
    constraints: Sequence[TrajectoryConstraint],
    x_init: np.ndarray,
    trust_scale: np.ndarray,
    settings: SQPSettings,
) -> SQPResult:
    """Solve the SQP at the horizon already set on ``qp`` (``qp.set_problem``), from ``x_init``.

    ``constraints`` are in the order of ``qp.structure.groups``. ``x_init`` (N, 18).
    """
    n = qp.n
    if x_init.shape != (n, 18):
        raise ValueError(f"x_init must be ({n}, 18), got {x_init.shape}")
    cols = [list(g.cols) for g in qp.structure.groups]
    names = [g.name for g in qp.structure.groups]
    weight = float(qp.weight.value)
    scale = np.broadcast_to(trust_scale, (n, 18))
    timings = {"linearise_s": 0.0, "qp_s": 0.0}
    margins = [
        float(settings.group_margins.get(name, settings.linearisation_margin)) for name in names
    ]
    solves = 0

    def linearisation(values: Sequence[ConstraintValue]):
        return [
            (v.value - v.upper + m, v.jacobian[:, :, c], None)
            for v, c, m in zip(values, cols, margins, strict=True)
        ]

    def smooth(x: np.ndarray) -> float:
        return 0.5 * weight * float(np.sum(x[:, QDD] ** 2))

    group_seconds = [0.0] * len(constraints)  # evaluation time per group, this call

    def eval_group(i: int, parts: tuple[np.ndarray, ...]) -> ConstraintValue:
        t0 = time.perf_counter()
        value = constraints[i].evaluate(*parts)
        dt = time.perf_counter() - t0
        group_seconds[i] += dt
        timings["linearise_s"] += dt
        _check_finite([value], [names[i]])
        return value

    def eval_timed(x: np.ndarray) -> list[ConstraintValue]:
        parts = _contiguous_parts(x)
        return [eval_group(i, parts) for i in range(len(constraints))]

    def eval_trial(
        x: np.ndarray, rejected: Callable[[float], bool]
    ) -> tuple[list[ConstraintValue] | None, float | None]:
        """Values and merit at a trial point, or (None, None) once the point is certain to fail
        its test: ``rejected(lower)`` for a lower bound ``lower`` of its merit.

        The groups are evaluated cheapest first (by their time so far in this call), and after
        each the merit is bounded from below by the evaluated violations alone (the others are
        ≥ 0; floating-point addition and multiplication are monotone, so the bound holds in
        floating point too and the accept/reject decision is exactly the one the full merit
        gives). Near the network's boundary most rejected trial points already fail on the
        cheap group: the collision query, the dearer one, is then skipped."""
        parts = _contiguous_parts(x)
        base = smooth(x)
        sums = [0.0] * len(constraints)
        vals: list[ConstraintValue | None] = [None] * len(constraints)
        order = sorted(range(len(constraints)), key=lambda i: group_seconds[i])
        for done, i in enumerate(order, start=1):
            vals[i] = eval_group(i, parts)
            sums[i] = float(np.sum(vals[i].violation))
            lazy = settings.lazy_trials and done < len(order)
            if lazy and rejected(base + penalty * float(sum(sums))):
                return None, None
        return vals, base + penalty * float(sum(sums))

    def solve_timed():
        nonlocal solves
        sol = qp.solve()
        solves += 1
        timings["qp_s"] += sol.solve_time_s
        return sol

    def backtrack(x_ref: np.ndarray, x_step: np.ndarray, merit_ref: float, predicted: float):
        """Points part-way along a rejected step, ``x_ref + α (x_step − x_ref)`` for α in
        ``settings.backtrack_steps``: the first whose actual merit decrease is at least
        ``accept_ratio`` × α × the QP's predicted decrease (the model merit is convex in α, so
        α × predicted is a lower bound of its decrease there). Both ends satisfy the linear
        constraints, so every such point does. Returns (x, values, merit, α) or Nones."""
        for alpha in settings.backtrack_steps:
            x_try = x_ref + alpha * (x_step - x_ref)
            needed = settings.accept_ratio * alpha * predicted
            vals, merit_try = eval_trial(x_try, partial(_decrease_below, merit_ref, needed))
            if vals is not None and merit_ref - merit_try >= needed:
                return x_try, vals, merit_try, alpha
        return None, None, None, None

    # Iteration 0: projection onto the linear constraints (+ linearised rows, penalised).
    penalty = settings.penalty_initial
    values = eval_timed(x_init)
    if (
        settings.stop_when_feasible
        and _violation_max(values) <= settings.constraint_tol
        and qp.linear_violation(x_init) <= settings.linear_tol
    ):
        # A warm start that already satisfies everything (e.g. the J-GOMP reference at its own
        # horizon): the unbounded projection QP would only move it to the minimum-acceleration
        # motion, which may violate the non-linear rows again.
        return SQPResult("feasible", x_init.copy(), _violation_max(values), 0, 0, "", timings)
    for trust0 in (settings.projection_trust, settings.projection_trust_retry):
        qp.set_iterate(x_init, scale * trust0, penalty, linearisation(values))
        sol = solve_timed()
        if sol.ok or "infeasible" in sol.status:
            break
    if not sol.ok:
        status = "linear_infeasible" if "infeasible" in sol.status else "qp_failure"
        return SQPResult(
            status, None, float("inf"), 0, solves, f"projection QP: {sol.status}", timings
        )
    x = sol.x
    values = eval_timed(x)
    viol_max = _violation_max(values)
    merit = smooth(x) + penalty * _violation_sum(values)
    trust = settings.trust_initial
    iterations = 0
    level_start_violation = viol_max
    history = [viol_max]  # worst violation after each iteration of the current penalty level
    accepted = [viol_max]  # ... after each accepted step only (the rate of actual progress)
    if viol_max <= settings.constraint_tol and settings.stop_when_feasible:
        return SQPResult("feasible", x, viol_max, iterations, solves, "", timings)

    while iterations < settings.max_iterations:
        iterations += 1
        qp.set_iterate(x, scale * trust, penalty, linearisation(values))
        sol = solve_timed()
        if not sol.ok:
            trust *= settings.trust_shrink
            if trust < settings.trust_min:
                return SQPResult(
                    "qp_failure", x, viol_max, iterations, solves, f"QP: {sol.status}", timings
                )
            continue
        # linearised violation of the true bound: the slack beyond the tightening margin
        lin_viol = sum(
            float(np.sum(np.maximum(sl - m, 0.0))) for sl, m in zip(sol.slack, margins, strict=True)
        )
        model_merit = smooth(sol.x) + penalty * lin_viol
        predicted = merit - model_merit
        log.debug(
            "it %d: merit %.6g model %.6g viol %.3g trust %.3g penalty %.3g",
            iterations,
            merit,
            model_merit,
            viol_max,
            trust,
            penalty,
        )
        converged_model = predicted <= settings.improvement_tol * max(1.0, abs(merit))
        if not converged_model:
            new_values, new_merit = eval_trial(
                sol.x, partial(_ratio_below, merit, predicted, settings.accept_ratio)
            )
            ratio = -np.inf if new_values is None else (merit - new_merit) / predicted
            step_x, alpha = sol.x, 1.0
            if ratio < settings.accept_ratio:
                step_x, new_values, new_merit, alpha = backtrack(x, sol.x, merit, predicted)
            if step_x is not None:
                x, values, merit = step_x, new_values, new_merit
                viol_max = _violation_max(values)
                accepted.append(viol_max)
                if alpha < 1.0:
                    trust *= alpha  # accepted part-way: the box that size of step fitted in
                elif ratio >= settings.grow_ratio:
                    trust = min(trust * settings.trust_grow, settings.trust_max)
                if viol_max <= settings.constraint_tol and settings.stop_when_feasible:
                    return SQPResult("feasible", x, viol_max, iterations, solves, "", timings)
            else:
                trust *= settings.trust_shrink
            history.append(viol_max)
            w = settings.stall_window
            crawling = len(history) > w and history[-1] > settings.stall_ratio * history[-1 - w]
            rate = None
            if settings.extrapolate_limit and not crawling:
                # the rate of accepted steps: rejected ones only shrink the trust box, and a
                # collapsing box leads to a higher penalty, not to the iteration limit
                rate = hopeless_rate(
                    accepted,
                    settings.constraint_tol,
                    settings.max_iterations - iterations,
                    settings.extrapolate_window or w,
                    settings.extrapolate_factor,
                )
            if rate is not None:
                return SQPResult(
                    "infeasible",
                    x,
                    viol_max,
                    iterations,
                    solves,
                    f"worst violation {viol_max:.3g} falling {1 - rate:.1%} per iteration: "
                    f"would not reach {settings.constraint_tol:g} within the iteration "
                    f"limit {settings.max_iterations}",
                    timings,
                )
            if trust >= settings.trust_min and not crawling:
                continue
        # Converged for this penalty (model predicts no progress, or the trust box collapsed).
        if viol_max <= settings.constraint_tol:
            return SQPResult("feasible", x, viol_max, iterations, solves, "", timings)
        stalled = viol_max > settings.stall_ratio * level_start_violation
        if penalty * settings.penalty_growth > settings.penalty_max or stalled:
            why = "stalled" if stalled else "still violated"

            return SQPResult(
                "infeasible",
                x,
                viol_max,
                iterations,
                solves,
                f"non-linear constraints {why}: worst violation {viol_max:.3g} at penalty "
                f"{penalty:.3g}",
                timings,
            )
        penalty *= settings.penalty_growth
        level_start_violation = viol_max
        history = [viol_max]
        accepted = [viol_max]
        trust = max(trust, settings.trust_initial)
        merit = smooth(x) + penalty * _violation_sum(values)
    if viol_max <= settings.constraint_tol:
        return SQPResult("feasible", x, viol_max, iterations, solves, "", timings)
    return SQPResult(
        "infeasible",
        x,
        viol_max,
        iterations,
        solves,
        f"iteration limit {settings.max_iterations} with violation {viol_max:.3g}",
        timings,
    )
