"""Learned warm start of the horizon search (DJ-GOMP's idea; docs/warm-start.md).

A :class:`LearnedWarmStart` (an immutable loaded network and its card, :mod:`gompst.learn.
warmstart`) guesses, for a GOMP-ST request, the answer's horizon and its trajectory. The planner
then starts the horizon search there, from that trajectory, and steps down one horizon at a time
(:meth:`gompst.planner.session.PlanSession.start`); everything else is unchanged: every horizon is
an SQP solve, the answer is the smallest horizon found feasible with the horizon below it tried
and failed, and the independent check decides the status. A guess therefore changes how many QPs
a plan costs, never what it may report as feasible.

The warm start applies only to requests it was trained for — preset ``gompst``, a constraint
model whose weights are among the card's ``models``, the card's ``t_step`` and the cell whose
obstacles it was drawn in; otherwise :meth:`LearnedWarmStart.guess` says why not and the planner
uses its default start.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["LearnedWarmStart", "WarmGuess", "model_weights_sha256"]


@dataclass(frozen=True)
class WarmGuess:
    """A guessed plan: ``horizon`` (steps) and ``x`` (horizon + 1, 18) = q, q̇, q̈ (rad, rad/s,
    rad/s²) at waypoints ``t_step`` apart, from rest at the start to rest at the goal in position
    (the first QP of the SQP projects it onto the discrete dynamics)."""

    horizon: int
    x: np.ndarray


@dataclass(frozen=True)
class WarmStartUse:
    """Whether a request used the warm start: ``used``; ``reason`` when it did not;
    ``predicted_horizon`` when it did."""

    used: bool
    reason: str = ""
    predicted_horizon: int | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "used": self.used,
            "reason": self.reason,
            "predicted_horizon": self.predicted_horizon,
        }


def model_weights_sha256(model_path: Path | str) -> str:
    """The SHA-256 of a learned constraint model's weights, as its card records it (the card is
    validated; raises :class:`gompst.learn.modelfile.ModelFileError`)."""
    from gompst.learn.modelfile import card_path_for, read_card

    return read_card(card_path_for(model_path)).weights_sha256


class LearnedWarmStart:
    """A loaded warm-start network (read-only; one per process, shared by every plan)."""

    def __init__(self, loaded: Any) -> None:
        self._module = loaded.module
        self.card = loaded.card
        self.path = Path(loaded.path)

    @classmethod
    def load(cls, path: Path | str) -> LearnedWarmStart:
        """Load ``<stem>.pt`` + ``<stem>.json``; raises :class:`gompst.learn.modelfile.
        ModelFileError` naming the file and field."""
        from gompst.learn.warmstart import load_warm_start

        return cls(load_warm_start(path))

    def not_applicable(
        self, planner: str, model_path: Path | str | None, obstacles: Any, t_step_s: float
    ) -> tuple[str, int | None]:
        """``(reason, model_index)``: the reason the warm start does not apply to this request
        (empty when it does) and the constraint model's one-hot index."""
        from gompst.learn.warmstart import environment_digest

        if planner != "gompst":
            return f"trained for gompst, not {planner}", None
        if abs(t_step_s - self.card.t_step_s) > 1e-9:
            return f"trained for t_step {self.card.t_step_s} s, not {t_step_s} s", None
        if model_path is None:
            return "no constraint model", None
        index = self.card.model_index(model_weights_sha256(model_path))
        if index is None:
            return f"not trained for the constraint model {model_path}", None
        if environment_digest(obstacles) != self.card.environment_sha256:
            return "trained in another cell (the obstacles differ)", None
        return "", index

    def guess(
        self,
        start_q: np.ndarray,
        goal_q: np.ndarray,
        mass_kg: float,
        d_safe: float,
        model_index: int,
        h0: int,
        t_step_s: float,
        h_max: int,
    ) -> WarmGuess:
        """The guessed plan of a request (shapes (6,); ``h0``: Ruckig's horizon estimate): the
        horizon ``⌈H_0 · exp(ρ̂) + offset⌉`` clipped to ``[h0 − 2, h_max]`` and the path through
        the predicted knots (a clamped cubic spline of the offsets from the minimum-jerk line, so
        velocities vanish at both ends), timed uniformly over it."""
        import torch
        from scipy.interpolate import CubicSpline

        from gompst.learn.warmstart import line_profile, request_inputs, start_horizon

        n_models = len(self.card.models)
        inputs = request_inputs(
            start_q[None], goal_q[None], [mass_kg], [d_safe], [model_index], n_models
        )
        with torch.no_grad():
            out = self._module(torch.as_tensor(inputs, dtype=torch.float64)).numpy()[0]
        horizon = min(h_max, int(start_horizon(h0, float(out[0]), self.card.horizon_offset_steps)))
        knots = self.card.knots
        tau_knots = np.arange(knots + 2) / (knots + 1)
        offsets = np.zeros((knots + 2, 6))
        offsets[1:-1] = out[1:].reshape(knots, 6)
        spline = CubicSpline(tau_knots, offsets, bc_type="clamped")
        tau = np.arange(horizon + 1) / horizon
        s, ds, dds = line_profile(tau)
        span = goal_q - start_q
        duration = horizon * t_step_s
        x = np.empty((horizon + 1, 18))
        x[:, 0:6] = start_q + s[:, None] * span + spline(tau)
        x[:, 6:12] = (ds[:, None] * span + spline(tau, 1)) / duration
        x[:, 12:18] = (dds[:, None] * span + spline(tau, 2)) / duration**2
        x[-1, 0:6] = goal_q
        x[-1, 6:] = 0.0
        return WarmGuess(horizon, x)
