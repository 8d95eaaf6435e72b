"""Metrics against brute-force definitions on random data."""

from __future__ import annotations

import numpy as np
import pytest

from gompst.learn.metrics import classification_metrics, reliability_curve, roc_auc


def test_roc_auc_equals_pair_count():
    rng = np.random.default_rng(0)
    y = rng.integers(0, 2, 200)
    p = np.round(rng.random(200) * 0.5 + 0.3 * y, 2)  # ties on purpose
    pos, neg = p[y == 1], p[y == 0]
    brute = np.mean((pos[:, None] > neg[None, :]) + 0.5 * (pos[:, None] == neg[None, :]))
    assert roc_auc(y, p) == pytest.approx(brute)
    assert np.isnan(roc_auc(np.zeros(5), np.ones(5)))


def test_confusion_metrics_and_reliability():
    y = np.array([1, 1, 0, 0, 0, 1])
    p = np.array([0.9, 0.4, 0.6, 0.1, 0.2, 0.7])
    m = classification_metrics(y, p)
    assert m["confusion"] == {"tp": 2, "fp": 1, "fn": 1, "tn": 2}
    assert m["precision"] == pytest.approx(2 / 3)
    assert m["recall"] == pytest.approx(2 / 3)
    assert m["accuracy"] == pytest.approx(4 / 6)
    rel = reliability_curve(y, p, n_bins=2)
    assert rel.count.tolist() == [3, 3]
    assert rel.observed_rate.tolist() == pytest.approx([1 / 3, 2 / 3])
    assert sum(r["count"] for r in rel.rows()) == 6
    with pytest.raises(ValueError, match="0 or 1"):
        classification_metrics(np.array([2]), np.array([0.5]))


def test_json_safe_replaces_non_finite():
    import json

    from gompst.learn.metrics import json_safe

    out = json_safe({"a": float("nan"), "b": [np.float64(1.5), np.inf], "c": np.int64(3)})
    assert out == {"a": None, "b": [1.5, None], "c": 3}
    json.dumps(out, allow_nan=False)
