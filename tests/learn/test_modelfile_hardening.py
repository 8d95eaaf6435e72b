"""Model files under adversarial input (issue 20, class 6): the card is validated like a schema
and weights that are NaN/inf are refused at load, always with the file named. Seeded."""

from __future__ import annotations

import hashlib
import io
import json
import math

import numpy as np
import pytest
import torch

from gompst.learn import modelfile
from gompst.learn.mlp import SuctionMLP
from gompst.learn.modelfile import ModelCard, ModelFileError, load_model, read_card, save_model


@pytest.fixture
def model_path(tmp_path):
    gen = torch.Generator().manual_seed(0)
    net = SuctionMLP(2, (8, 8))
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.randn(p.shape, generator=gen))
    mean = torch.arange(7, dtype=torch.float32)
    net.set_normalisation(mean, torch.full((7,), 2.0))
    card = ModelCard(
        h=2,
        t_step_s=0.024,
        hidden_sizes=(8, 8),
        normalisation={"mean": mean.tolist(), "std": [2.0] * 7},
        training_data_hash="abc",
        metrics={"roc_auc": float("nan"), "brier": 0.1},  # undefined metrics are written as NaN
    )
    path = tmp_path / "model.pt"
    save_model(path, net, card)
    return path


def _card(path):
    return json.loads(path.with_suffix(".json").read_text())


def _write_card(path, raw):
    path.with_suffix(".json").write_text(json.dumps(raw))


def _refused(path, *words):
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    message = str(info.value)
    assert str(path.parent) in message  # names the file
    for word in words:
        assert word in message, (word, message)
    return message


def test_a_card_with_nan_metrics_still_loads(model_path):
    loaded = load_model(model_path)
    assert math.isnan(loaded.card.metrics["roc_auc"])


#: A wrong value of each schema field (type or range), and the field named in the message.
WRONG_VALUES = {
    "h": ["2", 2.0, True, 0, -1, 10**6, None],
    "t_step_s": ["fast", 0, -0.024, 1e300, None, [0.024]],
    "hidden_sizes": ["8,8", [], [8, "8"], [8, 0], [8, 10**7], [8, True], {"a": 8}],
    "normalisation": [None, [], {"mean": [0] * 7}, {"mean": [0] * 7, "std": [1] * 6}],
    "training_data_hash": [None, 5, "", "   "],
    "input_definition": [None, 3, ["x"]],
    "frame": ["world", "tool0", "", 1, None],
    "metrics": [[1, 2], "good", 0.9],
    "training": [[1], "adam"],
    "weights_sha256": ["", None, "abc", "g" * 64, 7, "A" * 63],
    "format_version": [2, "1", 1.0, None],
}


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("field", sorted(WRONG_VALUES))
def test_each_card_field_is_validated(model_path, field, seed):
    rng = np.random.default_rng([60, seed, len(field)])
    values = WRONG_VALUES[field]
    value = values[int(rng.integers(len(values)))]
    raw = _card(model_path)
    raw[field] = value
    _write_card(model_path, raw)
    _refused(model_path, field.split(".")[0])


@pytest.mark.parametrize("seed", range(4))
def test_unknown_and_missing_card_fields(model_path, seed):
    rng = np.random.default_rng([61, seed])
    raw = _card(model_path)
    if seed % 2:
        name = "".join(rng.choice(list("abcdefgh_"), size=8))
        raw[name] = 1
        _write_card(model_path, raw)
        _refused(model_path, name, "not a model-card field")
    else:
        required = ["h", "t_step_s", "hidden_sizes", "normalisation", "training_data_hash",
                    "input_definition", "weights_sha256", "format_version"]  # fmt: skip
        name = str(rng.choice(required))
        del raw[name]
        _write_card(model_path, raw)
        _refused(model_path, name, "missing")


@pytest.mark.parametrize("seed", range(4))
def test_duplicate_keys_in_the_card_are_an_error(model_path, seed):
    rng = np.random.default_rng([62, seed])
    text = model_path.with_suffix(".json").read_text()
    raw = json.loads(text)
    key = str(rng.choice(sorted(raw)))
    dup = json.dumps({key: raw[key]})[1:-1]
    model_path.with_suffix(".json").write_text("{" + dup + ", " + text.strip()[1:])
    _refused(model_path, "duplicate key", key)


def test_nan_where_a_finite_number_is_needed(model_path):
    raw = _card(model_path)
    raw["normalisation"]["mean"][3] = float("nan")
    _write_card(model_path, raw)
    _refused(model_path, "normalisation")


@pytest.mark.parametrize("seed", range(6))
def test_nan_or_inf_weights_are_refused_at_load(model_path, seed):
    """A diverged training's weights, with a card that matches them (hash and shapes)."""
    rng = np.random.default_rng([63, seed])
    state = torch.load(model_path, weights_only=True)
    keys = [k for k, v in state.items() if v.is_floating_point() and v.numel()]
    key = str(rng.choice(keys))
    flat = state[key].view(-1)
    flat[int(rng.integers(flat.numel()))] = float(rng.choice([np.nan, np.inf, -np.inf]))
    buf = io.BytesIO()
    torch.save(state, buf)
    model_path.write_bytes(buf.getvalue())
    raw = _card(model_path)
    raw["weights_sha256"] = hashlib.sha256(buf.getvalue()).hexdigest()
    _write_card(model_path, raw)
    message = _refused(model_path, key)
    assert "NaN or inf" in message or "normalisation" in message


def test_oversized_files_are_refused_before_reading(model_path, monkeypatch):
    monkeypatch.setattr(modelfile, "MAX_CARD_BYTES", 100)
    _refused(model_path, "cap")
    monkeypatch.undo()
    monkeypatch.setattr(modelfile, "MAX_WEIGHTS_BYTES", 100)
    _refused(model_path, "model.pt", "cap")


@pytest.mark.parametrize("content", [b"\x00\x01\x02binary", b"\xff\xfe{\x00}", b"[1, 2, 3]", b""])
def test_a_card_of_the_wrong_kind(model_path, content):
    model_path.with_suffix(".json").write_bytes(content)
    with pytest.raises(ModelFileError, match=r"model\.json"):
        read_card(model_path.with_suffix(".json"))
