"""Cell parameters: validation names the key; trial draws stay in their ranges, are seeded."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from omegaconf import OmegaConf

from gompst.cell.params import CellParams, Randomised
from gompst.config import ConfigError


def test_nominal_values_are_the_configured_ones(params, cell):
    ph = cell.nominal()
    assert ph.friction_mu == pytest.approx(params.cell.cup.friction_mu.nominal)
    assert ph.ejector_vacuum_pa == pytest.approx(
        1e3 * params.cell.pneumatics.ejector_vacuum_kpa.nominal
    )
    assert ph.timestep_s <= 0.001
    assert ph.block_offset_m == (0.0, 0.0)


def test_trial_draws_in_range_and_reproducible(cell):
    randomised = {
        f.name: getattr(cell, f.name)
        for f in dataclasses.fields(cell)
        if isinstance(getattr(cell, f.name), Randomised)
    }
    assert len(randomised) >= 5  # vacuum, leak, friction, stiffnesses, sensor noise
    a = cell.sample_trial(np.random.default_rng(7))
    b = cell.sample_trial(np.random.default_rng(7))
    assert a == b
    seen_mu = set()
    for seed in range(40):
        ph = cell.sample_trial(np.random.default_rng(seed))
        r = cell.friction_mu
        assert r.low <= ph.friction_mu <= r.high
        r = cell.ejector_vacuum_kpa
        assert 1e3 * r.low <= ph.ejector_vacuum_pa <= 1e3 * r.high
        assert abs(ph.block_offset_m[0]) <= cell.placement_offset_mm * 1e-3
        assert abs(np.rad2deg(ph.block_yaw_rad)) <= cell.yaw_offset_deg
        assert 0.0 <= ph.sensor_phase_s < 1.0 / cell.sensor_rate_hz
        seen_mu.add(round(ph.friction_mu, 6))
    assert len(seen_mu) == 40


def _cfg_with(params, key, value):
    cfg = OmegaConf.to_container(params.cell, resolve=True)
    node = cfg
    parts = key.split(".")
    for part in parts[:-1]:
        node = node[part]
    if value is None:
        del node[parts[-1]]
    else:
        node[parts[-1]] = value
    return cfg


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("cup.axial_damping_n_s_m", None, "cell.cup.axial_damping_n_s_m"),
        ("timestep_s", 0.005, "cell.timestep_s"),
        ("cup.friction_mu.range", [0.7, 0.5], "cell.cup.friction_mu.range"),
        ("pneumatics.cup_volume_cm3", -1.0, "cell.pneumatics.cup_volume_cm3"),
        ("sensor.lag_s", "fast", "cell.sensor.lag_s"),
        ("lift.start_xyz_m", [0.5, 0.1], "cell.lift.start_xyz_m"),
    ],
)
def test_bad_config_names_the_key(params, key, value, match):
    with pytest.raises(ConfigError, match=match.replace(".", r"\.")):
        CellParams.from_config(_cfg_with(params, key, value))
