"""Synthetic labeled windows for the training tests (a test-only rule, never used for results)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest


def synthetic_windows(h: int, n_lifts: int, seed: int, augment: bool = False) -> pd.DataFrame:
    """Windows in the processed-table format; label = sustained load above a mass-scaled limit.

    Each lift is a smooth load pulse of random peak; the synthetic rule fails a window when the
    mean ‖s‖ over its last min(h, 3) samples exceeds ``60 / m`` m/s² (history-dependent).
    """
    rng = np.random.default_rng(seed)
    rows = []
    for lift in range(n_lifts):
        m = float(rng.choice([1.3, 1.5, 1.7, 2.0]))
        peak = rng.uniform(10, 70)
        t = np.arange(30) * 0.024
        pulse = peak * np.exp(-(((t - 0.35) / 0.12) ** 2))
        s = np.column_stack([0.3 * pulse, 0.1 * pulse, -9.81 - pulse]) + rng.normal(0, 0.3, (30, 3))
        norm = np.linalg.norm(s, axis=1)
        for end in range(h - 1, 30):
            win = s[end - h + 1 : end + 1]
            k = min(h, 3)
            label = int(norm[end - k + 1 : end + 1].mean() > 60.0 / m)
            row = {f"s{j}_{a}": win[j, i] for j in range(h) for i, a in enumerate("xyz")}
            row.update(mass_kg=m, label=label, lift_id=f"L{lift:04d}", augmented=False)
            row["t_end_s"] = float(t[end])
            rows.append(row)
            if label:
                break
    df = pd.DataFrame(rows)
    if augment:
        cols = [c for c in df.columns if c.startswith("s")]
        aug = []
        for _ in range(2):
            a = df.copy()
            eps = 0.05
            scale = np.where(a["label"] == 1, 1 + eps, 1 - eps)
            a[cols] = a[cols].to_numpy() * scale[:, None]
            a["augmented"] = True
            aug.append(a)
        df = pd.concat([df, *aug], ignore_index=True)
    return df


@pytest.fixture(scope="session")
def make_windows():
    return synthetic_windows
