"""Planner settings from the config: defaults, overrides, and errors naming the key."""

from __future__ import annotations

import pytest
from omegaconf import OmegaConf

from gompst.config import ConfigError
from gompst.planner.plan import PlannerSettings


def test_settings_from_committed_params(params):
    s = PlannerSettings.from_config(params)
    assert s.t_step_s == pytest.approx(params.planner.t_step_s)
    assert s.collision_margin_m == pytest.approx(params.planner.collision_margin_m)
    assert s.sqp.penalty_initial == pytest.approx(params.planner.sqp.penalty_initial)


@pytest.mark.parametrize(
    ("planner", "key"),
    [
        ({"pairs_per_waypoint": "three"}, "planner.pairs_per_waypoint"),
        ({"horizon_growth": 1.0}, "planner.horizon_growth"),
        ({"solver": "OSQP"}, "planner.solver"),
        ({"sqp": {"trust_radius": 1.0}}, "planner.sqp.trust_radius"),
        ({"capacity_blok": 4}, "planner.capacity_blok"),
        ({"solver_options": [1, 2]}, "planner.solver_options"),
    ],
)
def test_bad_settings_name_the_key(planner, key):
    cfg = OmegaConf.create({"planner": planner})
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        PlannerSettings.from_config(cfg)
