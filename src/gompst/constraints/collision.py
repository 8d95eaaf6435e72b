"""Collision avoidance as a :class:`~gompst.constraints.base.TrajectoryConstraint`.

Rows ``−d_p(q_t) ≤ −margin`` for the signed distances ``d_p`` of the robot's collision pairs
(links, gripper, held block against each obstacle, from :mod:`gompst.robot.collision`). To keep
the QP small and its structure fixed, each waypoint contributes its ``pairs_per_waypoint``
*nearest* pairs (TrajOpt keeps only pairs within a safety distance; the nearest-K rule has the same
effect with a constant row count): ``M = N · K`` rows, row ``t·K + k`` the ``k``-th nearest pair at
waypoint ``t`` (window width 1, ``index[row, 0] = t``). Which pairs are chosen may change from
one linearisation to the next; the SQP re-linearises every iteration, and the independent
feasibility check re-evaluates *all* pairs.

The Jacobian row is ``−∂d/∂q`` (the collision model's gradient, ``−nᵀ J_p(q)``) in the ``q``
columns of the 18-state; velocity and acceleration columns are zero
(:attr:`jacobian_columns` tells the planner so, and it keeps only the ``q`` block).
"""

from __future__ import annotations

import numpy as np

from gompst.constraints.base import STATE_DIM, ConstraintValue

__all__ = ["CollisionConstraint"]


class CollisionConstraint:
    """Signed distances ≥ ``margin_m`` at every waypoint (nearest ``pairs_per_waypoint`` pairs).

    ``collision_model``: a :class:`gompst.robot.collision.CollisionModel` (anything with
    ``distances_batch(q (N, 6)) -> (N, P)``, ``distances_and_gradients_batch(q) -> (N, P),
    (N, P, 6)`` and ``pair_names`` (P,)). ``margin_m`` in metres.
    """

    name = "collision"
    jacobian_columns = tuple(range(6))

    def __init__(self, collision_model, margin_m: float, pairs_per_waypoint: int = 3) -> None:
        if not np.isfinite(margin_m):
            raise ValueError(f"collision margin must be finite, got {margin_m}")
        n_pairs = len(collision_model.pair_names)
        if n_pairs == 0:
            raise ValueError("collision model has no collision pairs (no obstacles?)")
        if pairs_per_waypoint < 1:
            raise ValueError(f"pairs_per_waypoint must be >= 1, got {pairs_per_waypoint}")
        self.model = collision_model
        self.margin_m = float(margin_m)
        self.k = min(int(pairs_per_waypoint), n_pairs)
        self.pair_names = tuple(collision_model.pair_names)

    def _select(self, d: np.ndarray) -> np.ndarray:
        """(N, K) indices of the K nearest pairs per waypoint (ascending distance)."""
        if self.k == d.shape[1]:
            order = np.argsort(d, axis=1)
        else:
            part = np.argpartition(d, self.k - 1, axis=1)[:, : self.k]
            order = np.take_along_axis(part, np.argsort(np.take_along_axis(d, part, 1), 1), 1)
        return order

    def _pack(self, d: np.ndarray, grad: np.ndarray | None) -> ConstraintValue:
        n = d.shape[0]
        sel = self._select(d)
        dk = np.take_along_axis(d, sel, axis=1)  # (N, K)
        m = n * self.k
        jac = np.zeros((m, 1, STATE_DIM))
        if grad is not None:
            gk = np.take_along_axis(grad, sel[:, :, None], axis=1)  # (N, K, 6)
            jac[:, 0, 0:6] = -gk.reshape(m, 6)
        index = np.repeat(np.arange(n), self.k)[:, None]
        labels = None
        if grad is None:  # labels only for checks and reports: linearisations stay cheap
            labels = tuple(f"waypoint {t}: {self.pair_names[p]}" for t in range(n) for p in sel[t])
        return ConstraintValue(
            value=-dk.reshape(m),
            upper=np.full(m, -self.margin_m),
            index=index,
            jacobian=jac,
            labels=labels,
        )

    def evaluate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> ConstraintValue:
        """Values and q-Jacobians at the (N, 6) configurations ``q`` (qd, qdd unused)."""
        d, grad = self.model.distances_and_gradients_batch(
            np.asarray(q, dtype=float), nearest=self.k
        )
        return self._pack(np.asarray(d), np.asarray(grad))

    def values(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> ConstraintValue:
        d = self.model.distances_batch(np.asarray(q, dtype=float), nearest=self.k)
        return self._pack(np.asarray(d), None)

    def all_distances(self, q: np.ndarray) -> np.ndarray:
        """(N, P) signed distances of every pair (m), for independent checks."""
        return np.asarray(self.model.distances_batch(np.asarray(q, dtype=float)))
