"""The one small interface every non-linear trajectory constraint implements.

Like toppra's constraint families: collision, the analytic suction models and the learned network
are all :class:`TrajectoryConstraint` implementations, and the planner only sees this interface.

A trajectory of ``N = H + 1`` waypoints is given as arrays ``q, qd, qdd`` of shape ``(N, 6)``
(rad, rad/s, rad/s²). A constraint has ``M`` scalar rows ``value[k] <= upper[k]``. Row ``k``
depends on at most ``w`` waypoints (its *window*): ``index[k, j]`` is the waypoint of the
``j``-th window slot and ``jacobian[k, j, :]`` the derivative of ``value[k]`` with respect to that
waypoint's state ``x = (q, qd, qdd)`` flattened to 18 numbers (q first). Slots of the window that
repeat a waypoint (the start padding of a history window) carry their own partial derivative;
:meth:`ConstraintValue.dense_jacobian` sums them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

STATE_DIM = 18  # (q, qd, qdd) of a 6-joint arm


@dataclass(frozen=True)
class ConstraintValue:
    """Values and window Jacobians of ``M`` constraint rows ``value <= upper``.

    Shapes: ``value`` (M,), ``upper`` (M,), ``index`` (M, w) int, ``jacobian`` (M, w, 18).
    ``labels`` (M,) names each row for reports (for instance ``"waypoint 12"``).
    """

    value: np.ndarray
    upper: np.ndarray
    index: np.ndarray
    jacobian: np.ndarray
    labels: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        m = self.value.shape[0]
        if self.value.shape != (m,) or self.upper.shape != (m,):
            raise ValueError(
                f"value/upper must be (M,), got {self.value.shape}, {self.upper.shape}"
            )
        if self.index.ndim != 2 or self.index.shape[0] != m:
            raise ValueError(f"index must be (M, w), got {self.index.shape}")
        if self.jacobian.shape != (*self.index.shape, STATE_DIM):
            raise ValueError(
                f"jacobian must be (M, w, {STATE_DIM}) = {(*self.index.shape, STATE_DIM)}, "
                f"got {self.jacobian.shape}"
            )

    @property
    def violation(self) -> np.ndarray:
        """(M,) amount by which each row exceeds its bound (0 where satisfied)."""
        return np.maximum(self.value - self.upper, 0.0)

    @property
    def worst_violation(self) -> float:
        return float(self.violation.max(initial=0.0))

    def dense_jacobian(self, n_waypoints: int) -> np.ndarray:
        """(M, N * 18) Jacobian with respect to the stacked waypoint states."""
        m, w = self.index.shape
        dense = np.zeros((m, n_waypoints, STATE_DIM))
        rows = np.repeat(np.arange(m), w)
        np.add.at(dense, (rows, self.index.ravel()), self.jacobian.reshape(m * w, STATE_DIM))
        return dense.reshape(m, n_waypoints * STATE_DIM)


@runtime_checkable
class TrajectoryConstraint(Protocol):
    """A non-linear constraint on a whole trajectory: value and window Jacobian."""

    name: str

    def evaluate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> ConstraintValue:
        """Value and Jacobian at the trajectory ``(q, qd, qdd)``, each (N, 6)."""
        ...

    def values(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> ConstraintValue:
        """Like :meth:`evaluate` but the Jacobian may be left as zeros (cheaper checks)."""
        ...
