"""Training of the suction-failure network on labeled specific-force windows (paper §4.3).

Input tables are the processed windows of ``docs/architecture.md``
(``data/processed/h{h}/{train,test}.parquet``): columns ``s{j}_x, s{j}_y, s{j}_z`` for
``j = 0..h−1`` (tool frame, m/s², oldest first), ``mass_kg``, ``label`` (0/1), ``lift_id``,
``augmented`` (bool), ``t_end_s``.

Training: class-balanced binary cross-entropy (positive weight ``n_neg / n_pos`` of the training
rows), Adam, minibatches shuffled by a seeded ``torch.Generator``; a validation split of whole
lifts (by ``lift_id``) is taken from the training table, and early stopping keeps the weights of
the epoch with the lowest validation loss, measured on the validation lifts' non-augmented rows.
The input normalisation is fitted on the training rows. Same seed and data → same weights (on
CPU; the stage also enables ``torch.use_deterministic_algorithms``).
"""

from __future__ import annotations

import hashlib
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from torch import nn

from gompst.learn.metrics import classification_metrics, json_safe, reliability_curve
from gompst.learn.mlp import SuctionMLP

log = logging.getLogger(__name__)


class WindowDataError(ValueError):
    """A processed window table is missing, unreadable or lacks/mistypes a column."""


def window_columns(h: int) -> list[str]:
    """The 3h specific-force columns of a window table, in network input order."""
    return [f"s{j}_{ax}" for j in range(h) for ax in ("x", "y", "z")]


def read_windows(path: Path | str, h: int) -> pd.DataFrame:
    """Read and validate a processed window table for history ``h``."""
    path = Path(path)
    if not path.is_file():
        raise WindowDataError(f"{path}: window table not found")
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several types for a bad file
        raise WindowDataError(
            f"{path}: cannot read Parquet ({type(exc).__name__}: {exc})"
        ) from None
    validate_windows(df, h, str(path))
    return df


def validate_windows(df: pd.DataFrame, h: int, where: str = "window table") -> None:
    needed = [*window_columns(h), "mass_kg", "label", "lift_id", "augmented"]
    missing = [c for c in needed if c not in df.columns]
    if missing:
        raise WindowDataError(f"{where}: missing columns {missing} (for h={h})")
    extra = [c for c in df.columns if c.startswith(f"s{h}_")]
    if extra:
        raise WindowDataError(f"{where}: has columns {extra}: the table is for a longer history")
    values = df[[*window_columns(h), "mass_kg"]].to_numpy(dtype=float)
    if not np.all(np.isfinite(values)):
        raise WindowDataError(f"{where}: non-finite specific force or mass values")
    if not df["label"].isin([0, 1]).all():
        raise WindowDataError(f"{where}: column 'label' must be 0 or 1")
    if len(df) == 0:
        raise WindowDataError(f"{where}: no rows")


def features(df: pd.DataFrame, h: int) -> tuple[np.ndarray, np.ndarray]:
    """Network inputs (n, 3h+1) float32 and labels (n,) float32 of a window table."""
    x = np.array(df[[*window_columns(h), "mass_kg"]].to_numpy(dtype=np.float32), copy=True)
    y = np.array(df["label"].to_numpy(dtype=np.float32), copy=True)
    return x, y


def file_hash(*paths: Path | str) -> str:
    """SHA-256 over the bytes of the given files (the training data hash of a model card)."""
    digest = hashlib.sha256()
    for p in paths:
        digest.update(Path(p).read_bytes())
    return digest.hexdigest()


def split_by_lift(
    df: pd.DataFrame, fraction: float, rng: np.random.Generator
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Split whole lifts: ``fraction`` of the lift ids go to the second (validation) table.

    Lifts are stratified by whether they contain a failure, so both sides see failures.
    """
    lifts = df.groupby("lift_id")["label"].max()
    val_ids: list = []
    for _, ids in lifts.groupby(lifts):
        ids = np.array(sorted(ids.index))
        k = max(1, round(fraction * ids.size)) if ids.size > 1 else 0
        val_ids += list(rng.choice(ids, size=k, replace=False))
    is_val = df["lift_id"].isin(val_ids)
    return df[~is_val], df[is_val]


@dataclass(frozen=True)
class TrainConfig:
    """Hyper-parameters (conf/model). Learning rate per Adam step; epochs upper bound."""

    h: int
    hidden_sizes: tuple[int, ...]
    epochs: int = 30
    batch_size: int = 4096
    learning_rate: float = 1e-3
    weight_decay: float = 0.0
    validation_fraction: float = 0.15
    patience: int = 5
    seed: int = 0


@dataclass
class TrainResult:
    """The trained module (best validation epoch), the per-epoch history and a summary."""

    module: SuctionMLP
    history: list[dict[str, float]]
    best_epoch: int
    info: dict[str, Any] = field(default_factory=dict)


def init_parameters(module: nn.Module, generator: torch.Generator) -> None:
    """Seeded re-initialisation of every Linear layer (PyTorch's default U(±1/√fan_in))."""
    with torch.no_grad():
        for layer in module.modules():
            if isinstance(layer, nn.Linear):
                bound = 1.0 / math.sqrt(layer.in_features)
                layer.weight.copy_(
                    (torch.rand(layer.weight.shape, generator=generator) * 2 - 1) * bound
                )
                layer.bias.copy_(
                    (torch.rand(layer.bias.shape, generator=generator) * 2 - 1) * bound
                )


def _loss(module: SuctionMLP, x: torch.Tensor, y: torch.Tensor, pos_weight: torch.Tensor) -> float:
    with torch.no_grad():
        return float(
            nn.functional.binary_cross_entropy_with_logits(
                module.logits(x), y, pos_weight=pos_weight
            )
        )


def train_model(train_df: pd.DataFrame, config: TrainConfig) -> TrainResult:
    """Train on ``train_df`` (validated window table) with a lift-wise validation split."""
    validate_windows(train_df, config.h, "training table")
    rng = np.random.default_rng(config.seed)
    fit_df, val_df = split_by_lift(train_df, config.validation_fraction, rng)
    val_df = val_df[~val_df["augmented"].astype(bool)]
    if len(val_df) == 0 or val_df["label"].nunique() < 2:
        log.warning("validation split lacks one class; early stopping uses the training loss")
    x_fit, y_fit = features(fit_df, config.h)
    n_pos = float(y_fit.sum())
    n_neg = float(y_fit.size - n_pos)
    if n_pos == 0 or n_neg == 0:
        raise WindowDataError("training table needs both failure and non-failure windows")
    gen = torch.Generator().manual_seed(config.seed)
    module = SuctionMLP(config.h, config.hidden_sizes)
    init_parameters(module, gen)
    module.set_normalisation(torch.from_numpy(x_fit.mean(0)), torch.from_numpy(x_fit.std(0)))
    pos_weight = torch.tensor(n_neg / n_pos)
    xt, yt = torch.from_numpy(x_fit), torch.from_numpy(y_fit)
    if len(val_df):
        xv_np, yv_np = features(val_df, config.h)
        xv, yv = torch.from_numpy(xv_np), torch.from_numpy(yv_np)
    else:
        xv, yv = xt, yt
    opt = torch.optim.Adam(
        module.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )
    best_state = {k: v.clone() for k, v in module.state_dict().items()}
    best_loss, best_epoch, since_best = math.inf, 0, 0
    history: list[dict[str, float]] = []
    n = xt.shape[0]
    for epoch in range(1, config.epochs + 1):
        module.train()
        perm = torch.randperm(n, generator=gen)
        total = 0.0
        for start in range(0, n, config.batch_size):
            idx = perm[start : start + config.batch_size]
            opt.zero_grad()
            loss = nn.functional.binary_cross_entropy_with_logits(
                module.logits(xt[idx]), yt[idx], pos_weight=pos_weight
            )
            loss.backward()
            opt.step()
            total += float(loss.detach()) * idx.numel()
        module.eval()
        val_loss = _loss(module, xv, yv, pos_weight)
        with torch.no_grad():
            pv = module(xv).numpy()
        val_metrics = classification_metrics(yv.numpy(), pv)
        history.append(
            {
                "epoch": epoch,
                "train_loss": total / n,
                "val_loss": val_loss,
                "val_roc_auc": val_metrics["roc_auc"],
                "val_balanced_accuracy": val_metrics["balanced_accuracy"],
            }
        )
        log.info("epoch %d train %.4f val %.4f", epoch, total / n, val_loss)
        if val_loss < best_loss - 1e-6:
            best_loss, best_epoch, since_best = val_loss, epoch, 0
            best_state = {k: v.clone() for k, v in module.state_dict().items()}
        else:
            since_best += 1
            if since_best >= config.patience:
                break
    module.load_state_dict(best_state)
    module.eval()
    info = {
        "n_train_rows": int(n),
        "n_validation_rows": len(val_df),
        "n_train_lifts": int(fit_df["lift_id"].nunique()),
        "n_validation_lifts": int(val_df["lift_id"].nunique()) if len(val_df) else 0,
        "pos_weight": n_neg / n_pos,
        "best_epoch": best_epoch,
        "best_val_loss": best_loss,
        "epochs_run": len(history),
    }
    return TrainResult(module=module, history=history, best_epoch=best_epoch, info=info)


def predict(module: SuctionMLP, df: pd.DataFrame, batch: int = 65536) -> np.ndarray:
    """(n,) failure probabilities of a window table's rows."""
    x, _ = features(df, module.h)
    out = []
    with torch.no_grad():
        for start in range(0, x.shape[0], batch):
            out.append(module(torch.from_numpy(x[start : start + batch])).numpy())
    return np.concatenate(out) if out else np.zeros(0)


def evaluate_model(module: SuctionMLP, test_df: pd.DataFrame) -> dict[str, Any]:
    """Metrics on the held-out, non-augmented test rows; includes the reliability curve."""
    validate_windows(test_df, module.h, "test table")
    df = test_df[~test_df["augmented"].astype(bool)]
    p = predict(module, df)
    y = df["label"].to_numpy()
    metrics = classification_metrics(y, p)
    metrics["n_lifts"] = int(df["lift_id"].nunique())
    metrics["reliability"] = reliability_curve(y, p).rows()
    return metrics


def parse_architecture(name: str) -> tuple[int, ...]:
    """``"64x64"`` → ``(64, 64)``; ``ValueError`` naming the bad string."""
    try:
        sizes = tuple(int(p) for p in str(name).lower().split("x"))
    except ValueError:
        sizes = ()
    if not sizes or any(n < 1 for n in sizes):
        raise ValueError(f"architecture '{name}' must be hidden widths joined by 'x', e.g. '64x64'")
    return sizes


def train_and_save(
    train_path: Path | str,
    test_path: Path | str,
    config: TrainConfig,
    t_step_s: float,
    weights_path: Path | str,
):
    """Train on ``train_path``, evaluate on ``test_path``, write the model; returns
    ``(card, result, test_metrics)``."""
    from gompst.learn.modelfile import ModelCard, save_model

    train_df = read_windows(train_path, config.h)
    test_df = read_windows(test_path, config.h)
    result = train_model(train_df, config)
    metrics = evaluate_model(result.module, test_df)
    summary = {k: v for k, v in metrics.items() if k != "reliability"}
    card = ModelCard(
        h=config.h,
        t_step_s=float(t_step_s),
        hidden_sizes=config.hidden_sizes,
        normalisation={
            "mean": [float(v) for v in result.module.input_mean],
            "std": [float(v) for v in result.module.input_std],
        },
        training_data_hash=file_hash(train_path),
        metrics=json_safe({"test": summary, "validation_loss": result.info["best_val_loss"]}),
        training={**result.info, **{k: v for k, v in config.__dict__.items() if k != "h"}},
    )
    card = save_model(weights_path, result.module, card)
    return card, result, metrics
