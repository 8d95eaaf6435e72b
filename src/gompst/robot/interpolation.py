"""The setpoint stream the robot follows: quintic Hermite interpolation between waypoints.

A planned trajectory is waypoints ``(q, q̇, q̈)`` (each (N, 6): rad, rad/s, rad/s²) ``t_step``
apart. The cell's executor (:func:`gompst.cell.executor.resample`) sends the robot the quintic
Hermite interpolant of each step sampled every ``period`` — position, velocity and acceleration
continuous and exact at every waypoint. The planner's collision rows and the independent
feasibility check evaluate the same interpolant, from this one module, so that what is checked
is what the robot is sent.

On step ``t`` (waypoints ``t`` and ``t + 1``), in normalised time ``τ = (time − t·t_step) /
t_step ∈ [0, 1]``, the position is linear in the six end quantities::

    q(τ) = w₀ q_t + w₁ h q̇_t + w₂ h² q̈_t + w₃ q_{t+1} + w₄ h q̇_{t+1} + w₅ h² q̈_{t+1}

(``h = t_step``, each weight a quintic in ``τ``, the same for every joint):
:func:`hermite_weights` gives ``w(τ)`` — also the Jacobian of an interpolated position with
respect to the waypoint states.
"""

from __future__ import annotations

import numpy as np

__all__ = ["hermite_weights", "sample_times", "stream_of", "substeps"]


def substeps(t_step_s: float, period_s: float) -> int:
    """Samples per step of a stream at ``period_s`` (s): ``t_step_s / period_s``, which must be a
    positive integer (to 1e-6). Raises ``ValueError`` otherwise."""
    ratio = float(t_step_s) / float(period_s)
    s = round(ratio)
    if not (period_s > 0 and s >= 1 and abs(ratio - s) < 1e-6):
        raise ValueError(
            f"stream period {period_s} s must divide the waypoint spacing {t_step_s} s"
        )
    return s


def hermite_weights(tau: np.ndarray) -> np.ndarray:
    """(len(tau), 6) weights ``w(τ)`` of ``(q_t, h q̇_t, h² q̈_t, q_{t+1}, h q̇_{t+1},
    h² q̈_{t+1})`` in the interpolated position at normalised times ``tau`` (in [0, 1])."""
    t = np.asarray(tau, dtype=float).reshape(-1)
    t2, t3 = t * t, t * t * t
    t4, t5 = t3 * t, t3 * t2
    p1 = 10 * t3 - 15 * t4 + 6 * t5
    return np.stack(
        [
            1.0 - p1,
            t - 6 * t3 + 8 * t4 - 3 * t5,
            0.5 * t2 - 1.5 * t3 + 1.5 * t4 - 0.5 * t5,
            p1,
            -4 * t3 + 7 * t4 - 3 * t5,
            0.5 * t3 - t4 + 0.5 * t5,
        ],
        axis=1,
    )


def sample_times(duration_s: float, period_s: float) -> np.ndarray:
    """Sample instants (s) of a stream at ``period_s`` over ``[0, duration_s]``: every multiple of
    the period, and the end itself if it is not one."""
    n = int(np.floor(duration_s / period_s + 1e-9)) + 1
    t = np.minimum(np.arange(n) * period_s, duration_s)
    if t[-1] < duration_s - 1e-9:
        t = np.append(t, duration_s)
    return t


def stream_of(
    t_step_s: float, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, period_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The setpoint stream ``(t (M,), q (M, 6), q̇ (M, 6), q̈ (M, 6))`` sampled every
    ``period_s`` from the first waypoint to the last (which is the last sample)."""
    t_step = float(t_step_s)
    q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
    horizon = q.shape[0] - 1
    duration = horizon * t_step
    t = sample_times(duration, period_s)
    if horizon == 0:
        idx = [0] * len(t)
        return t, q[idx], qd[idx], qdd[idx]
    seg = np.minimum((t / t_step + 1e-9).astype(int), horizon - 1)
    tau = ((t - seg * t_step) / t_step)[:, None]
    h = t_step
    p0, v0, a0 = q[seg], qd[seg] * h, qdd[seg] * h * h
    p1, v1, a1 = q[seg + 1], qd[seg + 1] * h, qdd[seg + 1] * h * h
    # the quintic Hermite polynomial of the step in normalised time (Horner form)
    c0 = p0
    c1 = v0
    c2 = a0 / 2.0
    c3 = 10 * (p1 - p0) - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1
    c4 = -15 * (p1 - p0) + 8 * v0 + 7 * v1 + 1.5 * a0 - a1
    c5 = 6 * (p1 - p0) - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1
    pos = c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5))))
    vel = c1 + tau * (2 * c2 + tau * (3 * c3 + tau * (4 * c4 + tau * 5 * c5)))
    acc = 2 * c2 + tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5))
    return t, pos, vel / h, acc / (h * h)
