"""Augmentation of the training windows (paper §4.3, DESIGN §4).

Every training window is kept and joined by scaled copies so that it appears ``k`` times in
total: a failure window (label 1) ``augment_failure`` times with its specific force scaled by
``(1 + ε)``, a non-failure window (label 0) ``augment_success`` times scaled by ``(1 − ε)``.
Each copy draws its own ``ε ~ U(0, epsilon)`` from the given Generator (identical copies would
only re-weight the data). Scaling the whole window (all ``h`` samples, all three axes, gravity
included) keeps the label physically valid: a failure under a larger specific force still fails,
a hold under a smaller one still holds. Copies carry ``augmented = True``; only the training
split is augmented (the caller never passes test windows).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class AugmentConfig:
    """``epsilon`` (max ε, > 0 and < 1), total multiplicities ``augment_failure`` and
    ``augment_success`` (≥ 1; 1 = no copies)."""

    epsilon: float = 0.05
    augment_failure: int = 30
    augment_success: int = 4

    def __post_init__(self) -> None:
        if not 0.0 < self.epsilon < 1.0:
            raise ValueError(f"label.epsilon must be in (0, 1), got {self.epsilon}")
        for key in ("augment_failure", "augment_success"):
            if int(getattr(self, key)) < 1:
                raise ValueError(f"label.{key} must be ≥ 1, got {getattr(self, key)}")

    @classmethod
    def from_config(cls, cfg: Any) -> AugmentConfig:
        return cls(
            epsilon=float(cfg["epsilon"]),
            augment_failure=int(cfg["augment_failure"]),
            augment_success=int(cfg["augment_success"]),
        )


def augment(
    windows: pd.DataFrame, h: int, cfg: AugmentConfig, rng: np.random.Generator
) -> pd.DataFrame:
    """Original windows (``augmented = False``) followed by their scaled copies.

    ``windows`` has the columns ``s{j}_{x,y,z}`` (j < h), ``label`` and any others (copied
    unchanged). Rows of a label are copied in their input order; the result is deterministic
    given ``rng``'s state.
    """
    cols = [f"s{j}_{ax}" for j in range(h) for ax in ("x", "y", "z")]
    missing = [c for c in [*cols, "label"] if c not in windows.columns]
    if missing:
        raise ValueError(f"augment: window table lacks columns {missing}")
    base = windows.reset_index(drop=True).assign(augmented=False)
    parts = [base]
    for label, k, sign in ((1, cfg.augment_failure, 1.0), (0, cfg.augment_success, -1.0)):
        rows = base[base["label"] == label]
        n_copies = int(k) - 1
        if n_copies == 0 or rows.empty:
            continue
        eps = rng.uniform(0.0, cfg.epsilon, size=(n_copies, len(rows)))
        copies = pd.concat([rows] * n_copies, ignore_index=True)
        scale = (1.0 + sign * eps).reshape(-1, 1)
        copies[cols] = copies[cols].to_numpy() * scale
        copies["augmented"] = True
        parts.append(copies)
    return pd.concat(parts, ignore_index=True)
