"""Training (determinism, learning, lift-wise split) and model files (every failure mode)."""

from __future__ import annotations

import hashlib
import json
import zipfile

import numpy as np
import pandas as pd
import pytest
import torch

from gompst.learn.mlp import SuctionMLP
from gompst.learn.modelfile import ModelCard, ModelFileError, load_model, save_model
from gompst.learn.train import (
    TrainConfig,
    WindowDataError,
    evaluate_model,
    predict,
    read_windows,
    split_by_lift,
    train_model,
)


@pytest.fixture(scope="module")
def trained(make_windows):
    train = make_windows(3, 120, seed=1, augment=True)
    cfg = TrainConfig(h=3, hidden_sizes=(16, 16), epochs=40, batch_size=256, patience=8, seed=7)
    return train, cfg, train_model(train, cfg)


def test_training_learns_the_rule_on_held_out_lifts(trained, make_windows):
    _, _, result = trained
    test = make_windows(3, 60, seed=2)
    metrics = evaluate_model(result.module, test)
    assert metrics["roc_auc"] > 0.95
    assert metrics["balanced_accuracy"] > 0.85
    assert metrics["n"] == len(test)
    assert 1 <= result.best_epoch <= len(result.history)
    assert result.info["n_validation_lifts"] > 0


def test_training_is_deterministic(trained):
    train, cfg, result = trained
    again = train_model(train, cfg)
    for k, v in result.module.state_dict().items():
        assert torch.equal(v, again.module.state_dict()[k]), k
    assert [h["val_loss"] for h in again.history] == [h["val_loss"] for h in result.history]


def test_split_by_lift_has_no_shared_lifts(make_windows):
    df = make_windows(1, 50, seed=3, augment=True)
    a, b = split_by_lift(df, 0.2, np.random.default_rng(0))
    assert set(a["lift_id"]).isdisjoint(b["lift_id"])
    assert len(a) + len(b) == len(df)
    assert b.groupby("lift_id")["label"].max().sum() >= 1  # failures in validation


def test_bad_window_tables(tmp_path, make_windows):
    df = make_windows(2, 5, seed=0)
    with pytest.raises(WindowDataError, match="s1_z"):
        train_model(df.drop(columns=["s1_z"]), TrainConfig(h=2, hidden_sizes=(4,)))
    path = tmp_path / "train.parquet"
    df.to_parquet(path)
    with pytest.raises(WindowDataError, match="longer history"):
        read_windows(path, 1)
    path.write_bytes(b"PAR1 garbage")
    with pytest.raises(WindowDataError, match=r"train\.parquet"):
        read_windows(path, 2)


def _saved(tmp_path, h=2, t_step=0.024):
    gen = torch.Generator().manual_seed(0)
    net = SuctionMLP(h, (8, 8))
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.randn(p.shape, generator=gen))
    mean = torch.arange(3 * h + 1, dtype=torch.float32)
    std = torch.ones(3 * h + 1) * 2
    net.set_normalisation(mean, std)
    card = ModelCard(
        h=h,
        t_step_s=t_step,
        hidden_sizes=(8, 8),
        normalisation={"mean": mean.tolist(), "std": std.tolist()},
        training_data_hash="abc",
        metrics={"roc_auc": 0.9},
    )
    path = tmp_path / "model.pt"
    save_model(path, net, card)
    return net, path


def test_model_roundtrip(tmp_path, make_windows):
    net, path = _saved(tmp_path)
    loaded = load_model(path, expected_h=2, expected_t_step_s=0.024)
    df = make_windows(2, 5, seed=0)
    np.testing.assert_array_equal(predict(loaded.module, df), predict(net, df))
    assert loaded.card.metrics == {"roc_auc": 0.9}
    assert len(loaded.card.weights_sha256) == 64


def _edit_card(path, **changes):
    card_path = path.with_suffix(".json")
    raw = json.loads(card_path.read_text())
    raw.update(changes)
    card_path.write_text(json.dumps(raw))


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda p: p.write_bytes(p.read_bytes()[:100]), "weights_sha256"),
        (lambda p: p.with_suffix(".json").write_text("{trunc"), "not valid JSON"),
        (lambda p: p.with_suffix(".json").unlink(), "card not found"),
        (lambda p: p.unlink(), "weights file not found"),
        (lambda p: _edit_card(p, h=3), "normalisation.mean"),
        (lambda p: _edit_card(p, input_definition="joint_acc"), "input definition"),
        (lambda p: _edit_card(p, t_step_s="fast"), "t_step_s"),
        (lambda p: _edit_card(p, hidden_sizes=[8, 9]), "architecture needs"),
        (lambda p: _edit_card(p, normalisation=None), "normalisation"),
    ],
)
def test_bad_model_files_raise_model_file_error(tmp_path, mutate, match):
    _, path = _saved(tmp_path)
    mutate(path)
    with pytest.raises(ModelFileError, match=match):
        load_model(path)


def test_corrupt_archive_with_matching_checksum(tmp_path):
    """A card whose weights_sha256 matches a corrupt archive: the reader, not the hash, refuses."""
    _, path = _saved(tmp_path)
    data = bytearray(path.read_bytes())
    path.write_bytes(bytes(data[: len(data) // 2]))
    _edit_card(path, weights_sha256=hashlib.sha256(path.read_bytes()).hexdigest())
    with pytest.raises(ModelFileError, match="corrupt or truncated") as err:
        load_model(path)
    assert "Traceback" not in str(err.value)
    # A valid archive holding pickled code is refused by weights_only=True.
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("x/data.pkl", b"garbage")
    _edit_card(path, weights_sha256=hashlib.sha256(path.read_bytes()).hexdigest())
    with pytest.raises(ModelFileError, match=r"model\.pt"):
        load_model(path)


def test_mismatched_expectations(tmp_path):
    _, path = _saved(tmp_path, h=2, t_step=0.024)
    with pytest.raises(ModelFileError, match="h=2, expected h=6"):
        load_model(path, expected_h=6)
    with pytest.raises(ModelFileError, match=r"t_step_s=0\.024, expected 0\.016"):
        load_model(path, expected_t_step_s=0.016)
    with pytest.raises(ModelFileError, match="input definition"):
        load_model(path, expected_input_definition="other")


def test_wrong_dtype_table_is_rejected():
    df = pd.DataFrame(
        {
            "s0_x": [np.nan],
            "s0_y": [0.0],
            "s0_z": [0.0],
            "mass_kg": [1.0],
            "label": [0],
            "lift_id": ["a"],
            "augmented": [False],
        }
    )
    with pytest.raises(WindowDataError, match="non-finite"):
        train_model(df, TrainConfig(h=1, hidden_sizes=(4,)))
