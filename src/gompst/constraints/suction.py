"""Shared adapter of the suction constraints: specific force of a trajectory and its Jacobian.

Every suction-failure model (unimodal, multimodal, learned) is a function of the specific force
``s_t`` (tool frame ``suction_tool``, m/s², :mod:`gompst.robot.specific_force`) at the waypoints.
This module evaluates ``s`` and its derivative with respect to each waypoint's state
``x_t = (q_t, qd_t, qdd_t)`` (18 numbers, q first, as in :mod:`gompst.constraints.base`) once, and
defines the angle convention of the analytic models.

Angle convention: the suction normal of the grasped face, ``n_obj``, points from the object
towards the gripper, i.e. ``n_obj = −z_tool``. The load the cups must carry per unit mass is ``s``
(the cups exert ``m s`` on the block), so ``θ = angle(s, n_obj)`` with ``θ = 0`` meaning the load
pulls the block straight off the cups — a top-down grasp at rest has ``s = (0, 0, −9.81)`` and
``θ = 0``; ``θ = 90°`` is a pure shear load; ``θ > 90°`` pushes the block into the cups.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gompst.constraints.base import STATE_DIM
from gompst.robot.model import RobotModel

#: ``fn(robot, q, qd, qdd) -> object with s (N,3), d_q, d_qd, d_qdd (N,3,6)``
SpecificForceJacobianFn = Callable[..., object]


@dataclass(frozen=True)
class TrajectorySpecificForce:
    """``s`` (N, 3) m/s² in the tool frame and ``ds_dx`` (N, 3, 18) w.r.t. each waypoint state."""

    s: np.ndarray
    ds_dx: np.ndarray


def check_trajectory(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, ...]:
    """Validate ``q, qd, qdd`` as (N, 6) finite float arrays with the same N; returns them."""
    out = []
    for name, arr in (("q", q), ("qd", qd), ("qdd", qdd)):
        a = np.asarray(arr, dtype=float)
        if a.ndim != 2 or a.shape[1] != 6 or a.shape[0] < 1:
            raise ValueError(f"suction constraint: '{name}' must have shape (N, 6), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"suction constraint: '{name}' contains non-finite values")
        out.append(a)
    if not out[0].shape == out[1].shape == out[2].shape:
        raise ValueError(f"suction constraint: q, qd, qdd shapes differ: {[a.shape for a in out]}")
    return tuple(out)


def default_jacobian_fn() -> SpecificForceJacobianFn:
    from gompst.robot.specific_force import specific_force_jacobian

    return specific_force_jacobian


def default_value_fn() -> Callable[..., np.ndarray]:
    from gompst.robot.specific_force import specific_force

    return specific_force


def trajectory_specific_force(
    robot: RobotModel,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    jacobian_fn: SpecificForceJacobianFn | None = None,
) -> TrajectorySpecificForce:
    """Specific force of all N waypoints and its (N, 3, 18) state Jacobian."""
    q, qd, qdd = check_trajectory(q, qd, qdd)
    fn = jacobian_fn or default_jacobian_fn()
    jac = fn(robot, q, qd, qdd)
    s = np.asarray(jac.s, dtype=float).reshape(-1, 3)
    ds_dx = np.concatenate(
        [np.asarray(jac.d_q), np.asarray(jac.d_qd), np.asarray(jac.d_qdd)], axis=-1
    ).reshape(-1, 3, STATE_DIM)
    return TrajectorySpecificForce(s=s, ds_dx=ds_dx)


def load_angle(s: np.ndarray, eps: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Angle θ (rad, in [0, π]) between the load ``s`` (…, 3) and ``n_obj = −z``, and dθ/ds.

    ``θ = atan2(‖s_xy‖, −s_z)``. At ``s_xy = 0`` the angle has a cone point; the returned
    gradient there uses ``‖s_xy‖ + eps`` (finite, and zero in the xy directions).
    """
    s = np.asarray(s, dtype=float)
    rho = np.hypot(s[..., 0], s[..., 1])
    w = -s[..., 2]
    theta = np.arctan2(rho, w)
    r2 = rho**2 + w**2
    r2 = np.where(r2 > 0, r2, 1.0)
    rho_safe = np.maximum(rho, eps)
    grad = np.empty_like(s)
    # dθ = (w dρ − ρ dw) / (ρ² + w²), dρ = s_xy/ρ, dw = −ds_z.
    grad[..., 0] = w * s[..., 0] / rho_safe / r2
    grad[..., 1] = w * s[..., 1] / rho_safe / r2
    grad[..., 2] = rho / r2
    return theta, grad
