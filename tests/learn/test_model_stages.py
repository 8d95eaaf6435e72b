"""The train / select / analytic / compare_models stages end to end on synthetic windows."""

from __future__ import annotations

import importlib.util
import json

import pandas as pd
import pytest
from omegaconf import OmegaConf

from gompst.config import REPO_ROOT
from gompst.learn.modelfile import load_model


def _stage(name: str):
    spec = importlib.util.spec_from_file_location(
        f"stage_{name}", REPO_ROOT / "stages" / f"{name}.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def workspace(tmp_path_factory, make_windows):
    root = tmp_path_factory.mktemp("stages")
    cfg = OmegaConf.load(REPO_ROOT / "params.yaml")
    for key in ("processed", "models", "analytic", "results"):
        cfg.paths[key] = str(root / key)
    cfg.paths.analytic = str(root / "models" / "analytic")
    cfg.model.architectures = ["8x8", "16"]
    cfg.model.epochs = 6
    cfg.model.batch_size = 512
    cfg.model.analytic.a_grid_step_m_s2 = 0.25
    cfg.label.h_values = [1, 6]
    for h in (1, 6):
        out = root / "processed" / f"h{h}"
        out.mkdir(parents=True)
        make_windows(h, 80, seed=10, augment=True).to_parquet(out / "train.parquet")
        make_windows(h, 30, seed=11).to_parquet(out / "test.parquet")
    # the label stage's per-lift table: the static vacuum the analytic models are fed with
    pd.DataFrame(
        {
            "lift_id": [f"l{k}" for k in range(5)],
            "status": ["held", "failed", "held", "no_grasp", "held"],
            "vacuum_kpa": [14.0, 15.0, 16.0, 1.0, 14.5],
        }
    ).to_csv(root / "processed" / "lifts.csv", index=False)
    params = root / "params.yaml"
    OmegaConf.save(cfg, params)
    return root, str(params)


def test_train_select_analytic_compare(workspace):
    root, params = workspace
    train = _stage("train")
    for h in (1, 6):
        for arch in ("8x8", "16"):
            assert train.main(["--params", params, "train", "--h", str(h), "--arch", arch]) == 0
        assert train.main(["--params", params, "select", "--h", str(h)]) == 0
        loaded = load_model(root / "models" / f"h{h}" / "model.pt", expected_h=h)
        assert loaded.card.t_step_s == pytest.approx(0.024)
        selected = json.loads((root / "results" / "models" / f"h{h}_selected.json").read_text())
        assert selected["architecture"] in ("8x8", "16")
        assert selected["validation_loss"] == min(selected["candidates"].values())
    curve = pd.read_csv(root / "results" / "models" / "sweep" / "h6" / "16" / "training_curve.csv")
    assert list(curve.columns[:3]) == ["epoch", "train_loss", "val_loss"]
    assert _stage("analytic").main(["--params", params]) == 0
    source = json.loads((root / "results" / "models" / "analytic.json").read_text())["source"]
    assert source["vacuum_source"] == "logs"
    assert source["vacuum_kpa_gauge"] == pytest.approx(14.75)  # median of the 4 grasped lifts
    assert source["measured_static_vacuum_kpa"]["n_lifts"] == 4  # no_grasp left out
    assert source["datasheet_vacuum_kpa_gauge"] == pytest.approx(30.0)
    assert (root / "results" / "models" / "a_v_theta.png").stat().st_size < 300_000
    assert _stage("compare_models").main(["--params", params]) == 0
    table = pd.read_csv(root / "results" / "models" / "comparison.csv")
    assert list(table["model"]) == ["unimodal", "multimodal", "learned h=1", "learned h=6"]
    assert (table["n_lifts"] == 30).all()
    assert table["lift_accuracy"].between(0, 1).all()
