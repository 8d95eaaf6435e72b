"""params.yaml is exactly what composing conf/ gives, by our composer and by DVC's own."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

from gompst.config import REPO_ROOT, ConfigError, compose_params, get_float, get_int, load_params


def test_committed_params_equal_composed_conf():
    committed = yaml.safe_load((REPO_ROOT / "params.yaml").read_text())
    assert committed == compose_params(), (
        "params.yaml is stale: run `python -m gompst.config` after editing conf/"
    )


def test_dvc_compose_and_dump_gives_committed_params(tmp_path: Path):
    from dvc.utils.hydra import compose_and_dump

    out = tmp_path / "params.yaml"
    compose_and_dump(out, str(REPO_ROOT / "conf"), None, "config", str(tmp_path), [])
    assert out.read_text() == (REPO_ROOT / "params.yaml").read_text()


def test_tiny_experiment_composes():
    tiny = compose_params(["experiment=tiny"])
    assert tiny["experiment_name"] == "tiny"


def test_typed_getters_name_the_key(tmp_path: Path):
    path = tmp_path / "p.yaml"
    path.write_text(OmegaConf.to_yaml(OmegaConf.create({"a": {"n": "x", "f": 2}})))
    cfg = load_params(path)
    with pytest.raises(ConfigError, match=r"'a\.n' must be int"):
        get_int(cfg, "a.n")
    with pytest.raises(ConfigError, match=r"'a\.missing' is missing"):
        get_int(cfg, "a.missing")
    assert get_float(cfg, "a.f") == 2.0
    with pytest.raises(ConfigError, match="<= 1"):
        get_float(cfg, "a.f", maximum=1.0)


def test_missing_params_file_is_a_clear_error(tmp_path: Path):
    with pytest.raises(ConfigError, match="not found"):
        load_params(tmp_path / "nope.yaml")


TYPED_GROUPS = [
    ("planner", "gompst.planner.settings", "PlannerSettings", ()),
    ("planner.sqp", "gompst.planner.sqp", "SQPSettings", ()),
    ("robot", "gompst.robot.model", "RobotSettings", ()),
    ("gripper", "gompst.robot.model", "GripperSpec", ()),
    ("object", "gompst.robot.model", "ObjectSettings", ()),
    ("ingest", "gompst.data.ingest", "IngestConfig", ("robot_name",)),
    ("label", "gompst.data.label", "LabelSettings", ()),
    ("label.detector", "gompst.data.label", "LossDetector", ()),
    ("collect", "gompst.data.collect", "CollectConfig", ()),
]


@pytest.mark.parametrize(("group", "module", "name", "from_caller"), TYPED_GROUPS)
def test_typed_groups_have_their_values_only_in_conf(group, module, name, from_caller):
    """Each settings dataclass has no defaults, and its fields are exactly the group's keys
    (plus the few the caller supplies from another group), so every value lives in conf/ and
    `config.settings` builds it for both experiments."""
    import dataclasses
    import importlib

    from omegaconf import OmegaConf

    from gompst.config import settings

    cls = getattr(importlib.import_module(module), name)
    fields = dataclasses.fields(cls)
    assert all(f.default is dataclasses.MISSING for f in fields), name
    assert all(f.default_factory is dataclasses.MISSING for f in fields), name
    for experiment in ("paper", "tiny"):
        cfg = OmegaConf.create(compose_params([f"experiment={experiment}"]))
        node = OmegaConf.select(cfg, group)
        assert {f.name for f in fields} == set(node) | set(from_caller), (group, experiment)
        settings(cfg, group, cls, **{k: "ur5" for k in from_caller})
