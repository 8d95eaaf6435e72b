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
