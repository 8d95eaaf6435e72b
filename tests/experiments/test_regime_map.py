"""The regime map's level construction and summary (the chain itself runs in the stage)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from gompst.cell.params import CellParams
from gompst.config import ConfigError, compose_params, regime_view
from gompst.experiments.regime_map import (
    RegimeMapSettings,
    interpolate_cell,
    level_params,
    level_summary,
    regime_map_markdown,
)


@pytest.fixture(scope="module")
def raw():
    return compose_params()


def test_interpolation_hits_both_ends_and_stays_a_valid_cell(raw):
    a, b = raw["cells"]["paper"], raw["cells"]["strong"]
    assert interpolate_cell(a, b, 0.0) == a
    assert interpolate_cell(a, b, 1.0) == b
    rng = np.random.default_rng(3)
    for t in rng.uniform(0.0, 1.0, 20):
        cell = CellParams.from_config(interpolate_cell(a, b, float(t)))  # validates ranges
        lo = min(
            a["pneumatics"]["ejector_vacuum_kpa"]["nominal"],
            b["pneumatics"]["ejector_vacuum_kpa"]["nominal"],
        )
        hi = max(
            a["pneumatics"]["ejector_vacuum_kpa"]["nominal"],
            b["pneumatics"]["ejector_vacuum_kpa"]["nominal"],
        )
        assert lo <= cell.ejector_vacuum_kpa.nominal <= hi


def test_interpolation_refuses_what_cannot_be_interpolated():
    with pytest.raises(ConfigError, match=r"cell\.x"):
        interpolate_cell({"x": "a"}, {"x": "b"}, 0.5)
    with pytest.raises(ConfigError, match="different keys"):
        interpolate_cell({"x": 1.0}, {"y": 1.0}, 0.5)


def test_level_params_are_a_one_regime_pipeline_under_the_map_folder(raw):
    settings = RegimeMapSettings.from_config(_cfg(raw))
    params = level_params(raw, settings, 2, "data/regime_map")
    view = regime_view(params, "level2")
    assert params["experiment"]["regimes"] == ["level2"]
    assert view.paths.raw == "data/regime_map/level2/raw"
    assert view.paths.results == "data/regime_map/level2/results"
    assert list(view.ingest.raw_roots) == [view.paths.raw]
    assert view.collect.passes == settings.overrides["collect"]["passes"]
    assert list(view.label.h_values) == [6]


def _cfg(raw):
    from omegaconf import OmegaConf

    return OmegaConf.create(raw)


def test_level_summary_ratios_and_markdown():
    table1 = pd.DataFrame(
        {
            "method": ["jgomp", "jgomp", "gompst", "gompst"],
            "h": [np.nan, np.nan, 6, 6],
            "d_safe": [np.nan, np.nan, 0.5, 0.5],
            "mass_kg": [1.3, 1.5, 1.3, 1.5],
            "trials": [5, 5, 5, 5],
            "successes": [0, 1, 5, 4],
            "motion_time_s": [1.0, 1.0, 1.5, 2.0],
        }
    )
    out = level_summary(1, 0.25, 17.5, table1)
    st = out[out["method"] == "gompst"].iloc[0]
    assert st["success_rate"] == pytest.approx(0.9)
    assert st["time_ratio_to_jgomp"] == pytest.approx(1.75)
    assert out[out["method"] == "jgomp"].iloc[0]["time_ratio_to_jgomp"] == pytest.approx(1.0)
    md = regime_map_markdown(out)
    assert "GOMP-ST (6, 0.50)" in md
    assert "90 %, 1.75×" in md
    assert "| 17.5 |" in md
