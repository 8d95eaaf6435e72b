"""Independent feasibility check of a planned trajectory — judged on the trajectory itself.

Nothing here uses the QP, its status or its slacks. Every check recomputes from the trajectory
arrays (``q, qd, qdd`` of shape (H+1, 6) at ``t_step``), at the waypoints, and the collision check
also on the setpoint stream the robot is sent:

- ``dynamics_q`` / ``dynamics_qd``: residuals of the double integrator
  ``q_{t+1} − (q_t + q̇_t dt + ½ q̈_t dt²)`` (rad) and ``q̇_{t+1} − (q̇_t + q̈_t dt)`` (rad/s);
- ``start`` / ``goal``: distance of ``x_0`` / ``x_H`` from the requested configuration at rest
  (rad, rad/s, rad/s², max-norm over all 18 components);
- ``position`` / ``velocity`` / ``acceleration`` / ``jerk``: excess over the joint boxes and over
  ``|q̈_{t+1} − q̈_t| ≤ j_max dt`` (units of the quantity; jerk in rad/s³);
- ``collision``: ``margin − min signed distance`` over *every* collision pair (m), from a fresh
  evaluation of the collision model (not the planner's nearest-pair rows), at every sample of the
  interpolated setpoint stream when a ``stream_period_s`` is given
  (:func:`gompst.robot.interpolation.stream_of`, the cell executor's ``resample``), else at the
  waypoints; :attr:`FeasibilityReport.clearance` names the worst instant and pair;
- the suction constraint (its own name): excess of its rows over their bound (its units).

A check passes when its violation is at most its tolerance; the report names the worst check as a
ratio to its tolerance and gives each violation in its own units.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from gompst.constraints.base import TrajectoryConstraint
from gompst.robot.interpolation import stream_of

__all__ = [
    "DEFAULT_TOLERANCES",
    "Clearance",
    "FeasibilityReport",
    "check_feasibility",
    "measure_clearance",
]

DEFAULT_TOLERANCES = {
    "dynamics_q": 1e-6,
    "dynamics_qd": 1e-5,
    "start": 1e-6,
    "goal": 1e-5,
    "position": 1e-6,
    "velocity": 1e-5,
    "acceleration": 1e-4,
    "jerk": 1e-2,
    "collision": 1e-4,
    "suction": 1e-3,
}


@dataclass(frozen=True)
class Clearance:
    """The smallest signed distance (m) between the robot's bodies and the obstacles along a
    trajectory: at ``time_s`` (s from its start; ``sample`` of the checked configurations,
    ``period_s`` apart, None: the waypoints), between the bodies of ``pair``
    (``"<body>|<obstacle>"``)."""

    distance_m: float
    time_s: float
    pair: str
    sample: int
    period_s: float | None

    def describe(self) -> str:
        where = "waypoint" if self.period_s is None else "setpoint"
        return f"t = {self.time_s:.3f} s ({where} {self.sample}): {self.pair}"


@dataclass(frozen=True)
class FeasibilityReport:
    """Per-check violations (units of the check) and tolerances; ``worst`` the check with the
    largest violation / tolerance ratio and ``worst_violation`` its violation. ``clearance``: the
    collision check's worst instant and pair (None without a collision model)."""

    feasible: bool
    violations: dict[str, float]
    tolerances: dict[str, float]
    worst: str
    worst_violation: float
    details: dict[str, str] = field(default_factory=dict)
    clearance: Clearance | None = None

    @property
    def reason(self) -> str:
        if self.feasible:
            return ""
        where = self.details.get(self.worst, "")
        where = f" ({where})" if where else ""
        return (
            f"{self.worst} violated by {self.worst_violation:.3g} "
            f"(tolerance {self.tolerances[self.worst]:.3g}){where}"
        )


def _excess(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[float, tuple[int, ...]]:
    ex = np.maximum(np.maximum(lo - x, x - hi), 0.0)
    if ex.size == 0:
        return 0.0, ()
    i = np.unravel_index(int(np.argmax(ex)), ex.shape)
    return float(ex[i]), tuple(int(v) for v in i)


def check_feasibility(
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    t_step_s: float,
    *,
    q_min: np.ndarray,
    q_max: np.ndarray,
    qd_max: np.ndarray,
    qdd_max: np.ndarray,
    qddd_max: np.ndarray,
    start_q: np.ndarray,
    goal_q: np.ndarray,
    collision=None,
    margin_m: float = 0.0,
    stream_period_s: float | None = None,
    suction: Sequence[TrajectoryConstraint] = (),
    tolerances: dict[str, float] | None = None,
) -> FeasibilityReport:
    """Check every constraint on the (H+1, 6) arrays; see the module docstring.

    ``collision``: an object with ``all_distances(q (N, 6)) -> (N, P)`` (e.g. a
    :class:`~gompst.constraints.collision.CollisionConstraint`) and ``pair_names``, or None;
    ``stream_period_s`` (s): measure it on the setpoint stream sampled at this period (None: at
    the waypoints).
    ``suction``: constraints evaluated with their ``values`` method on the trajectory.
    """
    tol = {**DEFAULT_TOLERANCES, **(tolerances or {})}
    q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
    viol: dict[str, float] = {}
    details: dict[str, str] = {}
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))):
        inf = float("inf")
        return FeasibilityReport(False, {"finite": inf}, {"finite": 0.0, **tol}, "finite", inf)
    dt = float(t_step_s)
    res_q = q[1:] - (q[:-1] + qd[:-1] * dt + 0.5 * qdd[:-1] * dt * dt)
    res_qd = qd[1:] - (qd[:-1] + qdd[:-1] * dt)
    viol["dynamics_q"] = float(np.abs(res_q).max(initial=0.0))
    viol["dynamics_qd"] = float(np.abs(res_qd).max(initial=0.0))
    zeros = np.zeros(6)
    viol["start"] = float(np.abs(np.concatenate([q[0] - start_q, qd[0], qdd[0]])).max())
    viol["goal"] = float(np.abs(np.concatenate([q[-1] - goal_q, qd[-1], qdd[-1]])).max())
    for name, arr, lo, hi in (
        ("position", q, q_min, q_max),
        ("velocity", qd, -qd_max, qd_max),
        ("acceleration", qdd, -qdd_max, qdd_max),
    ):
        viol[name], at = _excess(arr, lo, hi)
        if viol[name] > 0:
            details[name] = f"waypoint {at[0]}, joint {at[1]}"
    jerk = np.diff(qdd, axis=0) / dt
    viol["jerk"], at = _excess(jerk, -qddd_max + zeros, qddd_max + zeros)
    if viol["jerk"] > 0:
        details["jerk"] = f"step {at[0]}, joint {at[1]}"
    clearance = None
    if collision is not None:
        clearance = measure_clearance(collision, q, qd, qdd, dt, stream_period_s)
        if clearance is not None:
            viol["collision"] = max(float(margin_m - clearance.distance_m), 0.0)
            if viol["collision"] > 0:
                details["collision"] = (
                    f"{clearance.describe()} at {clearance.distance_m:.4f} m (margin {margin_m} m)"
                )
    for c in suction:
        cv = c.values(q, qd, qdd)
        key = c.name
        tol.setdefault(key, tol["suction"])
        viol[key] = cv.worst_violation
        if viol[key] > 0 and cv.value.size:
            k = int(np.argmax(cv.value - cv.upper))
            label = cv.labels[k] if cv.labels else f"row {k}"
            details[key] = f"{label}: {cv.value[k]:.4g} > {cv.upper[k]:.4g}"
    ratios = {
        k: (v / tol[k] if tol[k] > 0 else (np.inf if v > 0 else 0.0)) for k, v in viol.items()
    }
    worst = max(ratios, key=lambda k: ratios[k])
    feasible = all(viol[k] <= tol[k] for k in viol)
    used_tol = {k: tol[k] for k in viol}
    return FeasibilityReport(feasible, viol, used_tol, worst, viol[worst], details, clearance)


def measure_clearance(
    collision,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    t_step_s: float,
    stream_period_s: float | None = None,
) -> Clearance | None:
    """The :class:`Clearance` of the (H+1, 6) waypoints ``q, qd, qdd`` at ``t_step_s`` over every
    pair of ``collision`` (``all_distances``, ``pair_names``), at the samples of the setpoint
    stream every ``stream_period_s`` (None: at the waypoints); None when there are no pairs."""
    if stream_period_s is None:
        times = np.arange(q.shape[0]) * float(t_step_s)
        configs = q
    else:
        times, configs, _, _ = stream_of(t_step_s, q, qd, qdd, stream_period_s)
    d = collision.all_distances(configs)
    if d.size == 0:
        return None
    k, p = np.unravel_index(int(np.argmin(d)), d.shape)
    return Clearance(
        float(d[k, p]), float(times[k]), collision.pair_names[p], int(k), stream_period_s
    )
