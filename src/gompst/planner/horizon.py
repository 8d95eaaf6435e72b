"""Time optimisation: the smallest feasible horizon ``H`` (motion time ``H · t_step``).

Search strategy (counted in QP solves, reported by the planner):

1. **Ruckig estimate.** ``T_r`` = duration of Ruckig's time-optimal, time-synchronised joint motion
   from start to goal at rest under the same velocity / acceleration / jerk limits (a few µs).
   The discrete J-GOMP problem (piecewise-constant acceleration, jerk bounded between steps) has
   its optimum within about one step of ``T_r`` (``docs/planner.md``): ``H_0 = ⌈T_r / t_step⌉``.
2. **Bracket.** Solve the SQP at the start horizon (``H_0``, or with a suction constraint the
   reference start, :func:`reference_start`, or the scaled estimate,
   :func:`scaled_estimate_start`). If feasible, gallop *down* by 1, 2, 4, … steps until a horizon
   fails (for J-GOMP this takes one or two tries, and a too-short horizon is rejected by the
   first QP, see ``sqp``). If infeasible, grow until feasible: by one step while the first
   (projection) QP proves the linear constraints alone infeasible (one QP solve each), else
   geometrically (``H ← ⌈H · growth⌉``); the last failure and the first success bracket the
   answer. With ``warm_from_failures`` each longer horizon starts from the last failed iterate of
   a shorter one, slowed down (lower accelerations: usually near-feasible).
3. **Bisect** the bracket. Each tried horizon is warm-started from the time-interpolated
   trajectory of the smallest feasible horizon found so far (before the first success: cold,
   or from a failure as above).
4. **Retry cold failures.** If the horizon just below the answer failed from a *cold* start
   (no feasible trajectory to interpolate yet — the SQP may have stalled in a local minimum, e.g.
   the arm threaded through an obstacle), it is solved once more warm-started from the feasible
   solution above it; if it succeeds the search gallops on down from it (1, 2, 4, … steps) to
   the next failure and bisects that bracket.

Feasibility in ``H`` is assumed monotone (a motion that fits in ``H`` steps fits in ``H + 1``:
waiting at the goal is allowed); the search returns the smallest horizon it *found* feasible.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "HorizonSearchResult",
    "StartChoice",
    "failure_start",
    "grown_horizon",
    "interpolate_warm_start",
    "reference_start",
    "ruckig_horizon",
    "ruckig_time_optimal",
    "scaled_estimate",
    "scaled_estimate_start",
    "search_horizon",
]

#: ``reference(H) -> (n, 18) | None``: the J-GOMP trajectory at horizon ``H`` (None if it fails)
Reference = Callable[[int], "np.ndarray | None"]
#: ``admissible(x, H) -> bool``: whether waypoints ``0..H`` of ``x`` satisfy every suction row
Admissible = Callable[[np.ndarray, int], bool]


def ruckig_time_optimal(
    start_q: np.ndarray,
    goal_q: np.ndarray,
    qd_max: np.ndarray,
    qdd_max: np.ndarray,
    qddd_max: np.ndarray,
) -> float:
    """Duration (s) of Ruckig's time-optimal synchronised motion, rest to rest. Shapes (6,)."""
    import ruckig

    dofs = len(start_q)
    inp = ruckig.InputParameter(dofs)
    inp.current_position = [float(v) for v in start_q]
    inp.current_velocity = [0.0] * dofs
    inp.current_acceleration = [0.0] * dofs
    inp.target_position = [float(v) for v in goal_q]
    inp.target_velocity = [0.0] * dofs
    inp.target_acceleration = [0.0] * dofs
    inp.max_velocity = [float(v) for v in qd_max]
    inp.max_acceleration = [float(v) for v in qdd_max]
    inp.max_jerk = [float(v) for v in qddd_max]
    traj = ruckig.Trajectory(dofs)
    result = ruckig.Ruckig(dofs).calculate(inp, traj)
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise ValueError(f"Ruckig could not compute a time-optimal motion: {result}")
    return float(traj.duration)


def ruckig_horizon(ruckig_time_s: float, t_step_s: float) -> int:
    """``H_0``: the steps of ``t_step_s`` that hold Ruckig's time-optimal duration (at least 1)."""
    return max(1, math.ceil(ruckig_time_s / t_step_s - 1e-9))


def interpolate_warm_start(x: np.ndarray, horizon_old: int, horizon_new: int, n: int) -> np.ndarray:
    """Time-rescale a trajectory from ``horizon_old`` to ``horizon_new`` steps (same ``dt``).

    ``x`` (N_old, 18) with waypoints ``0..horizon_old`` meaningful (later ones at the goal).
    Positions are resampled at ``τ = t · H_old / H_new`` (linear interpolation), velocities
    scaled by ``k = H_old / H_new``, accelerations by ``k²``. Returns (n, 18), padded with the
    final state. The result need not satisfy the discrete dynamics: the SQP's first QP projects.
    """
    k = horizon_old / horizon_new
    tau = np.arange(horizon_new + 1) * k
    src_t = np.arange(horizon_old + 1)
    out = np.empty((n, 18))
    for c in range(18):
        out[: horizon_new + 1, c] = np.interp(tau, src_t, x[: horizon_old + 1, c])
    out[: horizon_new + 1, 6:12] *= k
    out[: horizon_new + 1, 12:18] *= k * k
    out[horizon_new + 1 :] = out[horizon_new]
    out[horizon_new:, 6:] = 0.0
    return out


def grown_horizon(h: int, growth: float, h_max: int) -> int:
    """One geometric growth step from ``h``: ``⌈growth · h⌉``, at least ``h + 1``, at most
    ``h_max``."""
    return min(h_max, max(h + 1, math.ceil(h * growth)))


def failure_start(results: dict, below: list[int]) -> int:
    """The failed horizon whose iterate, slowed down, starts the next longer one: the last of
    ``below`` (ascending horizons with an iterate), unless its worst violation (``.violation``)
    is no lower than the one before it — then the failure that came closest (the smallest
    violation; the longer horizon of equal ones).

    Slowing a failed path down normally brings it closer to feasibility from horizon to horizon;
    when it does not, that path is a local minimum carried along, and more time does not repair
    it (the case that showed it: ``docs/planner.md``, horizon search)."""
    last = below[-1]
    if len(below) < 2:
        return last
    violation = {k: getattr(results[k], "violation", None) for k in below}
    if any(v is None for v in violation.values()) or violation[last] < violation[below[-2]]:
        return last
    return min(below, key=lambda k: (violation[k], -k))


@dataclass(frozen=True)
class StartChoice:
    """Where the horizon search starts: at ``horizon``; ``seed = (x, h_ref, h_from)`` is the
    J-GOMP reference ``x`` (at ``h_ref``) that stands in for a missing feasible solution at the
    horizons ``≥ h_from`` (interpolated to them); None: no reference."""

    horizon: int
    seed: tuple[np.ndarray, int, int] | None = None


def reference_start(
    h0: int, h_max: int, growth: float, reference: Reference, admissible: Admissible, tries: int = 3
) -> StartChoice:
    """Start of a suction-constrained search (``planner.reference_start``): the J-GOMP motion at
    ``H_0`` (Ruckig's bound) is what a cold start at ``H_0`` would begin from anyway, and at
    ``H_0`` it is nearly the only motion there is; if it violates a suction row the search starts
    one growth step higher, from that motion slowed down, rather than spending a full suction SQP
    on ``H_0`` first. When the collision-only SQP cannot clear the obstacles at ``H_0`` (it can
    stall with the arm through a box), the reference is tried at up to ``tries`` growing horizons.
    No reference at all: start at ``h0`` cold."""
    h_ref = h0
    for _ in range(tries):
        ref = reference(h_ref)
        if ref is not None:
            start = h_ref if admissible(ref, h_ref) else grown_horizon(h_ref, growth, h_max)
            return StartChoice(start, (ref, h_ref, start))
        h_ref = grown_horizon(h_ref, growth, h_max)
    return StartChoice(h0)


def scaled_estimate(ref: np.ndarray, h_ref: int, h_max: int, admissible: Admissible) -> int | None:
    """Smallest ``H ≥ h_ref`` at which the uniformly time-scaled ``ref`` (same path; speeds × k,
    accelerations × k², k = h_ref / H) is ``admissible`` — constraint evaluations only, no QP.
    Gallop then bisect (admissibility is assumed monotone in the slow-down); None if even
    ``h_max`` fails."""

    def ok(h: int) -> bool:
        return admissible(interpolate_warm_start(ref, h_ref, h, h + 1), h)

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


def scaled_estimate_start(
    h0: int,
    h_max: int,
    reference: Reference,
    admissible: Admissible,
    refine: Callable[[int, int], int] | None = None,
) -> StartChoice:
    """Start of a suction-constrained search at the opt-in estimate (``planner.scaled_estimate``):
    where the J-GOMP motion (the first of ``h0 .. h0 + 3`` that has one), uniformly slowed down,
    first satisfies the suction rows (:func:`scaled_estimate`; an upper estimate of the answer,
    usually feasible at once), warm-started from that slowed-down motion. ``refine(h_ref,
    h_est)`` may lower the estimate (``planner.min_acceleration_estimate``)."""
    for h_ref in range(h0, min(h0 + 3, h_max) + 1):
        ref = reference(h_ref)
        if ref is None:
            continue
        h_est = scaled_estimate(ref, h_ref, h_max, admissible)
        if h_est is None:
            return StartChoice(h0)
        start = refine(h_ref, h_est) if refine is not None else h_est
        return StartChoice(start, (ref, h_ref, h_est))
    return StartChoice(h0)


@dataclass
class HorizonSearchResult:
    """Smallest feasible horizon found (``None`` if none up to ``h_max``); per-horizon outcomes."""

    horizon: int | None
    solution: object | None
    tried: dict[int, str] = field(default_factory=dict)
    ruckig_time_s: float = 0.0
    h_max: int = 0


def search_horizon(
    solve_at: Callable[[int, np.ndarray | None, int | None], object],
    h_initial: int,
    h_max: int,
    growth: float = 1.2,
    h_floor: int = 0,
    gallop: bool = True,
    cold_retries: int = 0,
    warm_from_failures: bool = False,
) -> HorizonSearchResult:
    """Bracket-and-bisect for the smallest feasible horizon.

    ``solve_at(H, warm_x, warm_H)`` returns an object with ``.feasible``, ``.status`` and ``.x``
    (the SQP result); ``warm_x``/``warm_H`` is the smallest feasible trajectory so far to
    interpolate from (None: a cold start).
    ``h_initial ≥ 1``; horizons above ``h_max`` or at most ``h_floor`` (known infeasible, e.g.
    shorter than a proven lower bound) are never tried. ``gallop=False`` steps down by one
    from a feasible ``h_initial`` instead of 1, 2, 4, …. ``cold_retries``: how many warm
    failures just below the answer are retried from a cold start (step 4 of the module doc).
    """
    tried: dict[int, str] = {}
    results: dict[int, object] = {}
    best_h: int | None = None
    cold_failures: set[int] = set()
    retried: set[int] = set()

    def attempt(h: int, force_cold: bool = False) -> bool:
        nonlocal best_h
        cold = best_h is None or force_cold
        # Warm start from the smallest feasible trajectory. Before any success, a longer horizon
        # may start from the last failed iterate of a shorter one: slowed down to ``h`` steps it
        # is usually near-feasible (lower accelerations), while downwards a failed iterate makes
        # a poor start.
        src = (results[best_h].x, best_h) if not cold else (None, None)
        if cold and not force_cold and warm_from_failures:
            below = sorted(k for k in results if k < h and results[k].x is not None)
            if below:
                k = failure_start(results, below)
                src = (results[k].x, k)
        res = solve_at(h, src[0], src[1])
        results[h] = res
        tried[h] = res.status
        if cold and res.status not in ("feasible", "linear_infeasible"):
            cold_failures.add(h)
        else:
            cold_failures.discard(h)
        if res.feasible and (best_h is None or h < best_h):
            best_h = h
        return res.feasible

    def gallop_down(hi_good: int) -> tuple[int, int]:
        """From a feasible ``hi_good``, step down by 1, 2, 4, … to the first failure (or down to
        a failure already known below). Returns the new (lo_bad, hi_good) bracket."""
        step = 1
        while hi_good > h_floor + 1:
            known = [k for k, st in tried.items() if k < hi_good and st != "feasible"]
            floor = max(known, default=h_floor)
            cand = max(floor, hi_good - step)
            if cand == floor:
                return floor, hi_good  # the next step down is a known failure (or the floor)
            if attempt(cand):
                hi_good, step = cand, 2 * step if gallop else 1
            else:
                return cand, hi_good
        return h_floor, hi_good

    h = max(h_floor + 1, 1, min(h_initial, h_max))
    if attempt(h):
        lo_bad, hi_good = gallop_down(h)
    else:
        lo_bad = h
        while True:
            if h >= h_max:
                return HorizonSearchResult(None, None, tried, h_max=h_max)
            if tried[h] == "linear_infeasible":
                h += 1  # too short for the limits alone: the answer is close, and cheap to test
            else:
                h = grown_horizon(h, growth, h_max)
            if attempt(h):
                hi_good = h
                break
            lo_bad = h
    while True:
        while hi_good - lo_bad > 1:
            # the upper middle when the bracket is even: a failed SQP costs a few times a
            # successful warm one (docs/planner.md)
            mid = (hi_good + lo_bad + 1) // 2
            if attempt(mid):
                hi_good = mid
            else:
                lo_bad = mid
        # A non-linear failure from a cold start (no feasible trajectory to start from) may be a
        # local minimum of the SQP: retry it once from the neighbouring feasible solution, and
        # if it succeeds, bisect down to the next failure below it.
        if lo_bad >= 1 and lo_bad in cold_failures and lo_bad not in retried:
            retried.add(lo_bad)
            if attempt(lo_bad):
                # gallop on down from it rather than bisect to the floor: the answer is most
                # likely just below, and every failure costs a full SQP
                lo_bad, hi_good = gallop_down(lo_bad)
                continue
        # Conversely, a failure warm-started from the solution just above it may be that
        # solution's local minimum (the interpolated trajectory keeps its homotopy class):
        # retry it cold (``solve_at(H, None, None)``) a bounded number of times.
        if (
            cold_retries > 0
            and lo_bad >= 1
            and lo_bad == hi_good - 1
            and lo_bad not in retried
            and tried.get(lo_bad) == "infeasible"
        ):
            retried.add(lo_bad)
            cold_retries -= 1
            if attempt(lo_bad, force_cold=True):
                lo_bad, hi_good = gallop_down(lo_bad)
                continue
        break
    return HorizonSearchResult(hi_good, results[hi_good], tried, h_max=h_max)
