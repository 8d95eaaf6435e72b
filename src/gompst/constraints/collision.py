"""Collision avoidance as a :class:`~gompst.constraints.base.TrajectoryConstraint`.

Rows ``−d_p(q) ≤ −margin`` for the signed distances ``d_p`` of the robot's collision pairs
(links, gripper, held block against each obstacle, from :mod:`gompst.robot.collision`).

**Where the margin is kept.** With a ``stream_period_s`` (the planner's
``collision_check_period_s``) the rows hold on the setpoint stream the robot is sent: the quintic
Hermite interpolant between waypoints (:mod:`gompst.robot.interpolation`, the cell executor's
``resample``) sampled every ``stream_period_s``, ``S = t_step / stream_period`` samples per step.
Without one (``S = 1``) only the waypoints are constrained, as before issue 23 — 24 ms apart the
interpolant dipped up to 6.5 mm into the 10 mm margin (docs/planner.md).

**Rows.** To keep the QP small and its structure fixed, each step ``g`` (the samples ``s = 0 …
S−1`` of waypoints ``g → g+1``; the last waypoint is a step of its own) contributes its
``pairs_per_waypoint`` *nearest* pairs, each at its own worst sample of the step (TrajOpt keeps
only pairs within a safety distance and linearises at the time of closest approach; the nearest-K
rule has the same effect with a constant row count): ``M = N · K`` rows, row ``g·K + k`` the
``k``-th nearest pair of step ``g``, window ``(g, g+1)`` (``(N−1, N−1)`` for the last). Which
pairs and samples are chosen may change from one linearisation to the next; the SQP re-linearises
every iteration, and the independent feasibility check re-evaluates *all* pairs on the stream.

**Exactness.** Every pair is measured at the waypoints; between them a rigorous Lipschitz bound
(the largest distance of a body point from each joint axis × the joint displacement from the
nearer waypoint, :attr:`~gompst.robot.collision.CollisionModel.lever_arms`) clears most stream
samples, and only the (sample, pair) entries it cannot clear to ``margin + EXACT_WITHIN_M`` are
measured with coal. So a sample violates the margin in the rows exactly when it does in the
collision model. A linearisation re-measures the chosen rows at their samples with gradients.

**Jacobian.** An interpolated configuration is linear in the step's end states,
``q(τ) = Σ_b w_b(τ) c_b`` with ``c = (q_g, h q̇_g, h² q̈_g, q_{g+1}, h q̇_{g+1}, h² q̈_{g+1})``
(:func:`~gompst.robot.interpolation.hermite_weights`), so the row's derivative with respect to
waypoint ``g``'s ``(q, q̇, q̈)`` is ``−∂d/∂q · (w₀, h w₁, h² w₂)`` and with respect to ``g+1``'s
``−∂d/∂q · (w₃, h w₄, h² w₅)``, with ``∂d/∂q = −nᵀ J_p(q)`` the collision model's gradient.
The planner keeps only the ``q`` partials (``w₀``, ``w₃``; :attr:`jacobian_columns` tells it
so): with all 18 columns of both waypoints a row couples 36 QP variables instead of 12, which made
the QPs' compilation 7× and their solves 3.5× slower (a GOMP-ST plan of the 0.9 m problem, 33 s
instead of 5 s — docs/planner.md). The omitted terms are small (``h w₁ ≤ 0.004`` s) and the SQP
judges every step by the exact values, so an inexact Jacobian costs at most extra iterations.
"""

from __future__ import annotations

import numpy as np

from gompst.constraints.base import STATE_DIM, ConstraintValue
from gompst.robot.interpolation import hermite_weights, substeps

__all__ = ["EXACT_WITHIN_M", "CollisionConstraint"]

#: Stream samples whose distance may be below ``margin + EXACT_WITHIN_M`` (m) are measured; the
#: others keep a rigorous lower bound (a linearisation re-measures its rows exactly). 3 mm: rows
#: that late, small SQP steps can make active are exact; 1 cm measured 60 % more coal queries per
#: evaluation and no fewer QPs per plan (docs/planner.md).
EXACT_WITHIN_M = 0.003


class CollisionConstraint:
    """Signed distances ≥ ``margin_m`` at every waypoint, or at every sample of the interpolated
    setpoint stream (nearest ``pairs_per_waypoint`` pairs per step).

    ``collision_model``: a :class:`gompst.robot.collision.CollisionModel` (anything with
    ``distances_batch(q (N, 6), nearest) -> (N, P)``, ``distances_and_gradients_batch(q,
    nearest) -> (N, P), (N, P, 6)`` and ``pair_names`` (P,)). ``margin_m`` in metres.
    ``t_step_s`` / ``stream_period_s`` (s): the waypoint spacing and the stream's sample period
    (which must divide it); ``stream_period_s=None``: the waypoints only. ``velocity_terms``: the
    Jacobian also in the window's ``q̇, q̈`` columns (exact; see the module docstring for why the
    planner leaves them out). Raises ``ValueError``.
    """

    name = "collision"

    def __init__(
        self,
        collision_model,
        margin_m: float,
        pairs_per_waypoint: int = 3,
        *,
        t_step_s: float | None = None,
        stream_period_s: float | None = None,
        velocity_terms: bool = False,
    ) -> None:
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
        if stream_period_s is None:
            self.samples = 1
            self.t_step_s = None if t_step_s is None else float(t_step_s)
        else:
            if t_step_s is None:
                raise ValueError("a stream_period_s needs the waypoint spacing t_step_s")
            self.samples = substeps(t_step_s, stream_period_s)
            self.t_step_s = float(t_step_s)
        self.stream_period_s = None if self.samples == 1 else float(stream_period_s)
        self.velocity_terms = bool(velocity_terms) and self.samples > 1
        # (S, 6) interpolation weights of the samples s/S of a step
        self._weights = hermite_weights(np.arange(self.samples) / self.samples)

    @property
    def jacobian_columns(self) -> tuple[int, ...]:
        """State columns the rows' Jacobian fills: ``q`` only, unless ``velocity_terms``."""
        return tuple(range(STATE_DIM)) if self.velocity_terms else tuple(range(6))

    # ------------------------------------------------------------------ the stream
    def stream(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """((N−1)·S + 1, 6) configurations of the stream: sample ``g·S + s`` at ``τ = s/S`` of
        step ``g``, the last one the last waypoint."""
        q = np.asarray(q, dtype=float)
        if self.samples == 1 or q.shape[0] < 2:
            return q
        h = self.t_step_s
        qd, qdd = np.asarray(qd, dtype=float), np.asarray(qdd, dtype=float)
        ends = (q[:-1], h * qd[:-1], h * h * qdd[:-1], q[1:], h * qd[1:], h * h * qdd[1:])
        # elementwise sums in a fixed order, not a matmul: BLAS kernels may round differently
        # with the thread count or alignment, and plans must not depend on the worker layout
        w = self._weights
        inner = w[None, :, 0, None] * ends[0][:, None, :]
        for b in range(1, 6):
            inner = inner + w[None, :, b, None] * ends[b][:, None, :]
        return np.concatenate([inner.reshape(-1, q.shape[1]), q[-1:]], axis=0)

    def _stream_distances(self, q: np.ndarray, stream: np.ndarray) -> np.ndarray:
        """((N−1)·S + 1, P) distances on the stream: exact (within the model's broad phase)
        wherever they may come within ``margin + EXACT_WITHIN_M``, valid lower bounds elsewhere.

        The bound of a sample ``s`` of step ``g`` comes from the exact distances at the step's
        two waypoints: ``d_p(q(s)) ≥ d_p(q_a) − lever_arms[p] · |q(s) − q_a|`` for ``a = g,
        g+1`` (:attr:`CollisionModel.lever_arms`). Only the samples and pairs it cannot clear
        are measured — far from the obstacles or at slow motion most are not."""
        n, s = q.shape[0], self.samples
        at_waypoints = np.asarray(self.model.distances_batch(q))  # (N, P)
        if n == 1:
            return at_waypoints
        arms = np.asarray(self.model.lever_arms)  # (P, 6)
        inner = stream[:-1].reshape(n - 1, s, -1)  # (N−1, S, 6)

        def motion_bound(a: np.ndarray) -> np.ndarray:
            """(N−1, S, P) Σ_j arms[p, j] |q_j(s) − a_j| (elementwise, as in :meth:`stream`)."""
            dq = np.abs(inner - a[:, None, :])
            total = dq[..., 0, None] * arms[:, 0]
            for j in range(1, dq.shape[-1]):
                total = total + dq[..., j, None] * arms[:, j]
            return total

        bound = np.maximum(
            at_waypoints[:-1, None, :] - motion_bound(q[:-1]),
            at_waypoints[1:, None, :] - motion_bound(q[1:]),
        ).reshape((n - 1) * s, -1)
        bound[::s] = at_waypoints[:-1]  # sample 0 of a step is its waypoint: exact already
        need = bound < self.margin_m + EXACT_WITHIN_M
        rows = np.flatnonzero(need.any(axis=1))
        dist = np.concatenate([bound, at_waypoints[-1:]], axis=0)
        if rows.size:
            measured = np.asarray(self.model.distances_batch(stream[rows], only=need[rows]))
            dist[rows] = np.where(need[rows], measured, bound[rows])
        return dist

    def _select(self, d: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Per step the K nearest pairs at their worst samples: ``(N, K)`` pair indices and
        ``(N, K)`` sample indices into the stream, from the stream's distances ``d``."""
        s = self.samples
        p = d.shape[1]
        steps = np.full((n, s, p), np.inf)
        steps[: n - 1] = d[: (n - 1) * s].reshape(n - 1, s, p)
        steps[n - 1, 0] = d[-1]
        worst = np.argmin(steps, axis=1)  # (N, P) worst sample of each pair in each step
        step_min = np.take_along_axis(steps, worst[:, None, :], axis=1)[:, 0]  # (N, P)
        if self.k == p:
            pairs = np.argsort(step_min, axis=1)
        else:
            part = np.argpartition(step_min, self.k - 1, axis=1)[:, : self.k]
            order = np.argsort(np.take_along_axis(step_min, part, 1), 1)
            pairs = np.take_along_axis(part, order, 1)
        sample = np.take_along_axis(worst, pairs, axis=1) + np.arange(n)[:, None] * s
        return pairs, sample

    def _rows(self, q, qd, qdd, gradients: bool) -> ConstraintValue:
        q = np.asarray(q, dtype=float)
        n = q.shape[0]
        m = n * self.k
        if self.samples == 1:
            if gradients:
                d, grad = self.model.distances_and_gradients_batch(q, nearest=self.k)
            else:
                d, grad = self.model.distances_batch(q, nearest=self.k), None
            pairs, _ = self._select(np.asarray(d), n)
            rows = np.arange(n)[:, None]
            dk = np.asarray(d)[rows, pairs]
            gk = None if grad is None else np.asarray(grad)[rows, pairs]  # (N, K, 6)
            sample = np.repeat(np.arange(n)[:, None], self.k, axis=1)
        else:
            stream = self.stream(q, qd, qdd)
            dist = self._stream_distances(q, stream)
            pairs, sample = self._select(dist, n)
            dk, gk = dist[sample, pairs], None
            if gradients:
                # the chosen rows re-measured at their own samples, with gradients (exact also
                # where the screen kept a bound)
                at, where = np.unique(sample, return_inverse=True)
                where = where.reshape(sample.shape)
                only = np.zeros((at.size, dist.shape[1]), dtype=bool)
                only[where, pairs] = True
                d, grad = self.model.distances_and_gradients_batch(stream[at], only=only)
                dk = np.asarray(d)[where, pairs]
                gk = np.asarray(grad)[where, pairs]
        jac = np.zeros((m, 2 if self.samples > 1 else 1, STATE_DIM))
        if gk is not None:
            gk = gk.reshape(m, 6)
            if self.samples == 1:
                jac[:, 0, 0:6] = -gk
            else:
                h = self.t_step_s
                # (M, 6); the last waypoint is sample 0 of its step: weights (1, 0, …, 0)
                w = self._weights[(sample % self.samples).reshape(m)]
                scale = np.array([1.0, h, h * h])
                for slot in (0, 1):
                    for b in range(3 if self.velocity_terms else 1):
                        col = slice(6 * b, 6 * b + 6)
                        jac[:, slot, col] = -gk * (w[:, 3 * slot + b] * scale[b])[:, None]
        step = np.repeat(np.arange(n), self.k)
        if self.samples == 1:
            index = step[:, None]
        else:
            index = np.stack([step, np.minimum(step + 1, n - 1)], axis=1)
        labels = None
        if not gradients:  # labels only for checks and reports: linearisations stay cheap
            labels = tuple(
                self._label(int(g), int(s), self.pair_names[int(p)])
                for g, s, p in zip(step, sample.reshape(m), pairs.reshape(m), strict=True)
            )
        return ConstraintValue(
            value=-dk.reshape(m),
            upper=np.full(m, -self.margin_m),
            index=index,
            jacobian=jac,
            labels=labels,
        )

    def _label(self, step: int, sample: int, pair: str) -> str:
        if self.samples == 1:
            return f"waypoint {step}: {pair}"
        s = sample - step * self.samples
        t = None if self.t_step_s is None else step * self.t_step_s + s * self.stream_period_s
        return f"t = {t:.3f} s (step {step}, sample {s}/{self.samples}): {pair}"

    # ------------------------------------------------------------------ the protocol
    def evaluate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> ConstraintValue:
        """Values and Jacobians at the (N, 6) waypoint arrays (``qd``, ``qdd`` used only on the
        stream)."""
        return self._rows(q, qd, qdd, gradients=True)

    def values(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> ConstraintValue:
        return self._rows(q, qd, qdd, gradients=False)

    def all_distances(self, q: np.ndarray) -> np.ndarray:
        """(N, P) signed distances of every pair (m) at configurations ``q`` (N, 6), for
        independent checks."""
        return np.asarray(self.model.distances_batch(np.asarray(q, dtype=float)))
