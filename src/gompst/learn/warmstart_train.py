"""Training of the learned warm start (:mod:`gompst.learn.warmstart`): full-batch Adam on the
plans of the ``warmstart_data`` stage, the epoch picked and the horizon offset calibrated on a
seeded validation split."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from gompst.learn.train import init_parameters
from gompst.learn.warmstart import WarmStartNet

__all__ = ["WarmStartTrainConfig", "WarmStartTraining", "train_warm_start"]


@dataclass(frozen=True)
class WarmStartTrainConfig:
    """The ``warmstart.net`` group: ``knots`` path samples, ``hidden_sizes``, full-batch Adam for
    ``epochs`` with ``learning_rate`` and ``weight_decay``, ``validation_fraction`` of the
    training problems held out to pick the epoch and to calibrate the horizon offset at
    ``horizon_quantile`` (the fraction of predictions meant to be at or above the answer), and the
    ``seed`` of the initialisation and the validation split."""

    knots: int
    hidden_sizes: tuple[int, ...]
    epochs: int
    learning_rate: float
    weight_decay: float
    validation_fraction: float
    horizon_quantile: float
    seed: int

    def __post_init__(self) -> None:
        if self.knots < 1 or self.epochs < 1:
            raise ValueError("'knots' and 'epochs' must be >= 1")
        if not self.learning_rate > 0 or self.weight_decay < 0:
            raise ValueError("'learning_rate' must be > 0 and 'weight_decay' >= 0")
        if not 0.0 < self.validation_fraction < 1.0 or not 0.0 < self.horizon_quantile < 1.0:
            raise ValueError("'validation_fraction' and 'horizon_quantile' must be in (0, 1)")


@dataclass
class WarmStartTraining:
    """Outcome of :func:`train_warm_start`: the module, the calibrated offset, training info."""

    module: WarmStartNet
    horizon_offset_steps: float
    info: dict[str, Any]


def train_warm_start(
    inputs: np.ndarray,
    log_ratio: np.ndarray,
    knots: np.ndarray,
    h0: np.ndarray,
    horizon: np.ndarray,
    n_models: int,
    config: WarmStartTrainConfig,
) -> WarmStartTraining:
    """Fit the network on N feasible plans: ``inputs`` (N, 14 + n_models), ``log_ratio`` (N,)
    = log(H / H_0), ``knots`` (N, knots, 6) path offsets, ``h0`` and ``horizon`` (N,) steps.

    A seeded ``validation_fraction`` of the plans is held out: the epoch with the lowest
    validation loss is kept, and the horizon offset is the ``horizon_quantile`` of
    ``H − H_0·exp(predicted log ratio)`` over them. Raises ``ValueError`` with fewer than 4 plans.
    """
    n = len(inputs)
    if n < 4:
        raise ValueError(f"need at least 4 feasible plans to train a warm start, got {n}")
    rng = np.random.default_rng(config.seed)
    order = rng.permutation(n)
    n_val = max(1, round(config.validation_fraction * n))
    val, train = order[:n_val], order[n_val:]
    targets = np.column_stack([log_ratio, knots.reshape(n, -1)])
    module = WarmStartNet(n_models, config.knots, config.hidden_sizes).double()
    generator = torch.Generator().manual_seed(config.seed)
    init_parameters(module, generator)
    in_mean, in_std = inputs[train].mean(0), inputs[train].std(0)
    out_mean, out_std = targets[train].mean(0), targets[train].std(0)
    with torch.no_grad():
        module.input_mean.copy_(torch.as_tensor(in_mean))
        module.input_std.copy_(torch.as_tensor(np.maximum(in_std, 1e-6)))
        module.output_mean.copy_(torch.as_tensor(out_mean))
        module.output_std.copy_(torch.as_tensor(np.maximum(out_std, 1e-6)))
    x = torch.as_tensor(inputs, dtype=torch.float64)
    y = (torch.as_tensor(targets, dtype=torch.float64) - module.output_mean) / module.output_std
    # the horizon ratio decides how many QPs are spent; weigh it like all path offsets together
    weight = torch.ones(targets.shape[1], dtype=torch.float64)
    weight[0] = float(targets.shape[1] - 1)
    opt = torch.optim.Adam(
        module.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )

    def loss(idx: np.ndarray) -> torch.Tensor:
        return (((module.normalised(x[idx]) - y[idx]) ** 2) * weight).mean()

    best = (math.inf, -1, None)
    for epoch in range(config.epochs):
        opt.zero_grad()
        loss(train).backward()
        opt.step()
        with torch.no_grad():
            v = float(loss(val))
        if v < best[0]:
            best = (v, epoch, {k: t.clone() for k, t in module.state_dict().items()})
    module.load_state_dict(best[2])
    module.eval()
    with torch.no_grad():
        pred = module(x[val]).numpy()
    shortfall = horizon[val] - h0[val] * np.exp(pred[:, 0])
    offset = float(np.quantile(shortfall, config.horizon_quantile))
    info = {
        "plans": n,
        "validation_plans": int(n_val),
        "best_epoch": int(best[1]),
        "validation_loss": float(best[0]),
        "validation_horizon_mae_steps": float(np.mean(np.abs(shortfall))),
    }
    return WarmStartTraining(module, offset, info)
