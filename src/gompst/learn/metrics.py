"""Binary-classification metrics of the failure predictor (no scikit-learn dependency).

All functions take ``y_true`` (n,) in {0, 1} and ``p`` (n,) predicted failure probabilities.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import rankdata


def _check(y_true: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y = np.asarray(y_true).astype(int).reshape(-1)
    p = np.asarray(p, dtype=float).reshape(-1)
    if y.shape != p.shape:
        raise ValueError(f"labels {y.shape} and probabilities {p.shape} differ in shape")
    if not np.all((y == 0) | (y == 1)):
        raise ValueError("labels must be 0 or 1")
    if not np.all(np.isfinite(p)):
        raise ValueError("probabilities must be finite")
    return y, p


def roc_auc(y_true: np.ndarray, p: np.ndarray) -> float:
    """Area under the ROC curve (Mann–Whitney U with mid-ranks for ties); NaN if one class."""
    y, p = _check(y_true, p)
    n_pos = int(y.sum())
    n_neg = y.size - n_pos
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(p)
    return float((ranks[y == 1].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


@dataclass(frozen=True)
class Reliability:
    """Reliability (calibration) curve: per probability bin, mean prediction, observed rate, n."""

    bin_edges: np.ndarray
    mean_predicted: np.ndarray
    observed_rate: np.ndarray
    count: np.ndarray

    @property
    def expected_calibration_error(self) -> float:
        ok = self.count > 0
        if not ok.any():
            return float("nan")
        gap = np.abs(self.mean_predicted[ok] - self.observed_rate[ok])
        return float(np.sum(gap * self.count[ok]) / self.count[ok].sum())

    def rows(self) -> list[dict[str, float]]:
        return [
            {
                "bin_low": float(self.bin_edges[k]),
                "bin_high": float(self.bin_edges[k + 1]),
                "mean_predicted": float(self.mean_predicted[k]),
                "observed_rate": float(self.observed_rate[k]),
                "count": int(self.count[k]),
            }
            for k in range(self.count.size)
            if self.count[k] > 0
        ]


def reliability_curve(y_true: np.ndarray, p: np.ndarray, n_bins: int = 10) -> Reliability:
    """Equal-width bins on [0, 1]; empty bins have NaN means and count 0."""
    y, p = _check(y_true, p)
    edges = np.linspace(0.0, 1.0, n_bins + 1)
    which = np.clip(np.digitize(p, edges[1:-1]), 0, n_bins - 1)
    count = np.bincount(which, minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_p = np.bincount(which, weights=p, minlength=n_bins) / count
        rate = np.bincount(which, weights=y, minlength=n_bins) / count
    return Reliability(edges, mean_p, rate, count)


def classification_metrics(y_true: np.ndarray, p: np.ndarray, threshold: float = 0.5) -> dict:
    """Accuracy, precision, recall, F1, balanced accuracy, ROC AUC, Brier score, ECE, counts."""
    y, p = _check(y_true, p)
    pred = p >= threshold
    tp = int(np.sum(pred & (y == 1)))
    fp = int(np.sum(pred & (y == 0)))
    fn = int(np.sum(~pred & (y == 1)))
    tn = int(np.sum(~pred & (y == 0)))
    n = y.size
    precision = tp / (tp + fp) if tp + fp else float("nan")
    recall = tp / (tp + fn) if tp + fn else float("nan")
    specificity = tn / (tn + fp) if tn + fp else float("nan")
    f1 = 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else float("nan")
    return {
        "n": n,
        "n_positive": int(y.sum()),
        "threshold": threshold,
        "accuracy": (tp + tn) / n if n else float("nan"),
        "precision": precision,
        "recall": recall,
        "specificity": specificity,
        "balanced_accuracy": (recall + specificity) / 2,
        "f1": f1,
        "roc_auc": roc_auc(y, p),
        "brier": float(np.mean((p - y) ** 2)) if n else float("nan"),
        "ece": reliability_curve(y, p).expected_calibration_error,
        "confusion": {"tp": tp, "fp": fp, "fn": fn, "tn": tn},
    }


def json_safe(obj):
    """Copy of nested dicts/lists with NaN/inf floats replaced by None (strict JSON)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj
