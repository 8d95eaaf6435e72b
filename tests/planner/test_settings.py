"""Planner settings from the config: every value from conf/, and errors naming the key."""

from __future__ import annotations

import dataclasses

import pytest
from omegaconf import OmegaConf

from gompst.config import ConfigError, compose_params, settings
from gompst.planner import PlannerSettings, SQPSettings


def test_settings_from_committed_params(params):
    s = settings(params, "planner", PlannerSettings)
    assert s.t_step_s == pytest.approx(params.planner.t_step_s)
    assert s.collision_margin_m == pytest.approx(params.planner.collision_margin_m)
    assert s.sqp.penalty_initial == pytest.approx(params.planner.sqp.penalty_initial)
    assert s.sqp.backtrack_steps == (0.5, 0.25)  # a tuple, as the field says
    assert isinstance(s.sqp, SQPSettings)


def test_every_knob_is_in_conf_and_nowhere_else():
    """The dataclasses have no defaults: each field is a line of conf/planner/default.yaml, and
    the YAML has no key the dataclasses do not know (the builder rejects unknown keys)."""
    planner = compose_params()["planner"]
    for cls, node in ((PlannerSettings, planner), (SQPSettings, planner["sqp"])):
        fields = dataclasses.fields(cls)
        assert all(f.default is dataclasses.MISSING for f in fields), cls.__name__
        assert all(f.default_factory is dataclasses.MISSING for f in fields), cls.__name__
        assert {f.name for f in fields} == set(node), cls.__name__


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"pairs_per_waypoint": "three"}, "planner.pairs_per_waypoint"),
        ({"horizon_growth": 1.0}, "planner"),
        ({"solver": "OSQP"}, "planner"),
        ({"sqp": {"trust_radius": 1.0}}, "planner.sqp.trust_radius"),
        ({"capacity_blok": 4}, "planner.capacity_blok"),
        ({"solver_options": [1, 2]}, "planner.solver_options"),
        ({"sqp": {"max_iterations": 2.5}}, "planner.sqp.max_iterations"),
        ({"sqp": {"backtrack_steps": [0.5, 1.0]}}, "planner"),
    ],
)
def test_bad_settings_name_the_key(params, change, key):
    plain = OmegaConf.to_container(params, resolve=True)
    for name, value in change.items():
        if isinstance(value, dict):
            plain["planner"][name].update(value)
        else:
            plain["planner"][name] = value
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        settings(plain, "planner", PlannerSettings)


def test_a_missing_knob_is_named(params):
    plain = OmegaConf.to_container(params, resolve=True)
    del plain["planner"]["sqp"]["stall_window"]
    with pytest.raises(ConfigError, match=r"planner\.sqp\.stall_window"):
        settings(plain, "planner", PlannerSettings)
