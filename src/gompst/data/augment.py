"""Augmentation of the training windows (paper §4.3).

Every training window is kept and joined by scaled copies so that it appears ``k`` times in
total: a failure window (label 1) ``augment_failure`` times with its specific force scaled by
``(1 + ε)``, a non-failure window (label 0) ``augment_success`` times scaled by ``(1 − ε)``.
Each copy draws its own ``ε ~ U(0, epsilon)`` from the given Generator (identical copies would
only re-weight the data). Scaling the whole window (all ``h`` samples, all three axes, gravity
included) keeps the label physically valid: a failure under a larger specific force still fails,
a hold under a smaller one still holds. Copies carry ``augmented = True``; only the training
split is augmented (the caller never passes test windows).

With ``symmetry = "d4"`` each copy is also mapped by a random element of the gripper's symmetry
group: four cups at the corners of a square holding a square block are unchanged by rotations
of k·90° about the suction axis and by the mirror images, so a window whose lateral specific
force ``(s_x, s_y)`` (tool frame) is rotated or mirrored that way has the same outcome. This is
datasheet geometry (``gripper.cup_spacing_m`` square, ``object.footprint_m`` square), not the
cell's hidden physics. Without it the vertical lifts only ever tilt the load along one tool
axis, and a transport that tilts the block about the other axis is out of the data's reach.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class AugmentConfig:
    """``epsilon`` (max ε, > 0 and < 1), total multiplicities ``augment_failure`` and
    ``augment_success`` (≥ 1; 1 = no copies), ``symmetry`` (``none`` or ``d4``: copies also
    rotated / mirrored by the square gripper's symmetries). From the ``label`` group
    (``gompst.data.label.LabelSettings.augment``). Raises ``ValueError`` out of range."""

    epsilon: float
    augment_failure: int
    augment_success: int
    symmetry: str

    def __post_init__(self) -> None:
        if not 0.0 < self.epsilon < 1.0:
            raise ValueError(f"'epsilon' must be in (0, 1), got {self.epsilon}")
        if self.symmetry not in SYMMETRIES:
            raise ValueError(
                f"'symmetry' must be one of {sorted(SYMMETRIES)}, got {self.symmetry!r}"
            )
        for key in ("augment_failure", "augment_success"):
            if int(getattr(self, key)) < 1:
                raise ValueError(f"'{key}' must be ≥ 1, got {getattr(self, key)}")


def _d4_matrices() -> np.ndarray:
    """(8, 2, 2) the rotations by k·90° and their mirror images (the square's symmetries)."""
    rotations = [
        np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        for a in np.arange(4) * np.pi / 2
    ]
    mirror = np.diag([1.0, -1.0])
    return np.round(np.array([*rotations, *(r @ mirror for r in rotations)]))


SYMMETRIES = {"none": np.eye(2)[None], "d4": _d4_matrices()}


def augment(
    windows: pd.DataFrame, h: int, cfg: AugmentConfig, rng: np.random.Generator
) -> pd.DataFrame:
    """Original windows (``augmented = False``) followed by their scaled copies.

    ``windows`` has the columns ``s{j}_{x,y,z}`` (j < h), ``label`` and any others (copied
    unchanged). Rows of a label are copied in their input order; the result (with a fresh
    0..n-1 index) is deterministic given ``rng``'s state. Raises ``ValueError`` naming the
    missing columns.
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
        values = copies[cols].to_numpy() * scale
        group = SYMMETRIES[cfg.symmetry]
        if len(group) > 1:
            # one group element per copy, applied to (s_x, s_y) of every sample of its window
            element = group[rng.integers(0, len(group), size=len(copies))]
            xyz = values.reshape(len(copies), h, 3)
            xyz[:, :, :2] = np.einsum("nab,njb->nja", element, xyz[:, :, :2])
            values = xyz.reshape(len(copies), 3 * h)
        copies[cols] = values
        copies["augmented"] = True
        parts.append(copies)
    return pd.concat(parts, ignore_index=True)
