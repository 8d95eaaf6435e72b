"""Configuration: compose ``conf/`` with Hydra, read the committed ``params.yaml``, and build the
typed settings objects library code takes.

Stages never use ``@hydra.main`` (DVC composes ``conf/`` itself on ``dvc exp run`` and overwrites
``params.yaml``); they call :func:`load_params`. :func:`compose_params` reproduces DVC's
composition so a test can check that ``params.yaml`` and ``conf/`` never drift.

**Regimes.** The composed parameters hold one virtual cell per regime (``cells.<name>``, a file
of ``conf/cell/`` each) and the regimes the experiment runs (``experiment.regimes``; the first is
the headline). Every stage and command works on one regime: :func:`regime_view` (applied by
:func:`load_params`) puts that regime's cell at ``cell``, its name at ``regime``, and replaces
``{regime}`` in every string value by the name, so ``paths.raw: data/{regime}/raw`` becomes
``data/paper/raw``. ``dvc.yaml`` spells the same folders with ``${item}``.

Library code never reads the composed config: it takes settings dataclasses (e.g.
``gompst.planner.PlannerSettings``) that :func:`settings` builds from one config group, as an
OmegaConf structured config: an unknown key, a value of the wrong type or a missing one raises
:class:`ConfigError` naming the key. The dataclasses carry no defaults; every value lives in
``conf/`` (a new knob is one YAML line and one field).
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypeVar

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

T = TypeVar("T")

REPO_ROOT = Path(__file__).resolve().parents[2]


class ConfigError(ValueError):
    """A configuration value is missing or has the wrong type or range; names the key."""


def compose_params(overrides: Sequence[str] = (), config_dir: Path | None = None) -> dict[str, Any]:
    """Compose ``conf/config.yaml`` with Hydra overrides into a plain resolved dict."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    config_dir = (config_dir or REPO_ROOT / "conf").resolve()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir), version_base=None):
        cfg = compose(config_name="config", overrides=list(overrides))
    return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]


def write_params(path: Path, overrides: Sequence[str] = ()) -> None:
    """Write the composed configuration to ``path`` (as DVC does on ``dvc exp run``)."""
    from gompst.io import atomic_write_text

    atomic_write_text(path, OmegaConf.to_yaml(OmegaConf.create(compose_params(overrides))))


HEADLINE = "headline"  # ``regime`` argument: the experiment's first regime
REGIME_TOKEN = "{regime}"


def regimes(cfg: DictConfig | dict[str, Any]) -> list[str]:
    """The regimes of ``experiment.regimes`` (the first is the headline); each must have a cell
    in ``cells``. Raises :class:`ConfigError` naming the key."""
    if isinstance(cfg, DictConfig):
        names = get(cfg, "experiment.regimes", list)
        cells = OmegaConf.select(cfg, "cells")
    else:  # read the plain dict as it is: wrapping all of it in OmegaConf costs ~0.05 s
        experiment = cfg.get("experiment")
        names = experiment.get("regimes") if isinstance(experiment, dict) else None
        if names is None:
            raise ConfigError("config key 'experiment.regimes' is missing")
        if not isinstance(names, list):
            raise ConfigError(
                f"config key 'experiment.regimes' must be list, got {type(names).__name__} "
                f"{names!r}"
            )
        cells = cfg.get("cells")
    if not names or not all(isinstance(n, str) and n for n in names):
        raise ConfigError(
            f"config key 'experiment.regimes' must be a non-empty list of names, got {names}"
        )
    if not isinstance(cells, DictConfig | dict):
        raise ConfigError("config key 'cells' is missing (one cell per regime, conf/cell/<name>)")
    missing = [n for n in names if n not in cells]
    if missing:
        raise ConfigError(
            f"config key 'experiment.regimes' names {missing}, which have no cell in 'cells' "
            f"(have {sorted(cells)})"
        )
    return list(names)


def _substitute(node: Any, regime: str) -> Any:
    if isinstance(node, dict):
        return {k: _substitute(v, regime) for k, v in node.items()}
    if isinstance(node, list):
        return [_substitute(v, regime) for v in node]
    if isinstance(node, str):
        return node.replace(REGIME_TOKEN, regime)
    return node


def regime_view(cfg: DictConfig | dict[str, Any], regime: str = HEADLINE) -> DictConfig:
    """The parameters of one regime: ``cell`` = ``cells.<regime>``, ``regime`` = its name,
    ``{regime}`` replaced in every string value, ``cells`` dropped (a stage sees only its own
    regime's cell). ``regime`` may be any key of ``cells`` (the regime map adds its levels
    there); :data:`HEADLINE` is the first of ``experiment.regimes``. Read-only result."""
    plain = OmegaConf.to_container(cfg, resolve=True) if OmegaConf.is_config(cfg) else dict(cfg)
    names = regimes(plain)
    name = names[0] if regime == HEADLINE else regime
    cells = plain.get("cells") or {}
    if name not in cells:
        raise ConfigError(f"regime '{name}' has no cell in 'cells' (have {sorted(cells)})")
    view = _substitute({k: v for k, v in plain.items() if k != "cells"}, name)
    view["cell"] = cells[name]
    view["regime"] = name
    out = OmegaConf.create(view)
    OmegaConf.set_readonly(out, True)
    return out


def load_params(path: Path | str = "params.yaml", regime: str | None = HEADLINE) -> DictConfig:
    """Load a composed ``params.yaml`` (read-only) as the view of ``regime``
    (:func:`regime_view`; default the headline regime; ``None``: the file as it is, all
    regimes' cells under ``cells``). A file without ``cells`` (a single cell at ``cell``, e.g.
    written by hand) is returned as it is whatever ``regime`` says. The file is read strictly by
    :func:`gompst.inputfiles.load_yaml_file` (size cap, UTF-8, YAML 1.2 core schema, duplicate
    keys refused). Raises :class:`ConfigError` naming the file."""
    from gompst.inputfiles import InputFileError, load_yaml_file

    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: parameter file not found (run `dvc exp run` or compose conf/)")
    try:
        raw = load_yaml_file(path)
    except InputFileError as exc:
        raise ConfigError(str(exc)) from None
    if not isinstance(raw, dict):
        raise ConfigError(
            f"{path}: expected a mapping of config groups at the top level, got "
            f"{type(raw).__name__} (is this a params.yaml?)"
        )
    bad_keys = [k for k in raw if not isinstance(k, str)]
    if bad_keys:
        raise ConfigError(f"{path}: top-level key {bad_keys[0]!r} is not a string")
    try:
        cfg = OmegaConf.create(raw)
    except OmegaConfBaseException as exc:
        raise ConfigError(f"{path}: not a valid configuration ({exc})") from None
    if regime is not None and "cells" in cfg:
        try:
            return regime_view(cfg, regime)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None
    OmegaConf.set_readonly(cfg, True)
    return cfg


#: Keys whose values are periods, rates, limits or masses: they must be > 0 wherever they appear
#: (a zero period divides by zero, a negative limit makes every motion infeasible).
POSITIVE_KEY_PATTERN = re.compile(r"(period|timestep|t_step|rate_hz|_limit_|mass_kg|density)")


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int | float):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "list"
    if isinstance(value, dict):
        return "mapping"
    return type(value).__name__


def _check_node(value: Any, reference: Any, key: str, file: str) -> None:
    kind, want = _kind(value), _kind(reference)
    if want == "null":
        return
    if kind != want:
        raise ConfigError(f"{file}: config key '{key}' must be a {want}, got {kind} {value!r}")
    if kind == "number":
        if not math.isfinite(value):
            raise ConfigError(f"{file}: config key '{key}' must be finite, got {value}")
        leaf = key.rsplit(".", 1)[-1]
        if POSITIVE_KEY_PATTERN.search(leaf) and not value > 0:
            raise ConfigError(f"{file}: config key '{key}' must be > 0, got {value}")
    elif kind == "mapping":
        for sub, ref in reference.items():
            if sub not in value:
                raise ConfigError(f"{file}: config key '{key}.{sub}' is missing")
            _check_node(value[sub], ref, f"{key}.{sub}", file)
    elif kind == "list":
        numeric = bool(reference) and all(_kind(r) == "number" for r in reference)
        for i, item in enumerate(value):
            if numeric:
                _check_node(item, reference[0], f"{key}[{i}]", file)
                leaf = key.rsplit(".", 1)[-1]
                if POSITIVE_KEY_PATTERN.search(leaf) and not item > 0:
                    raise ConfigError(f"{file}: config key '{key}[{i}]' must be > 0, got {item}")


def check_params(
    cfg: DictConfig,
    groups: Sequence[str],
    file: Path | str = "params",
    reference: DictConfig | Path | str | None = None,
    regime: str | None = HEADLINE,
) -> None:
    """Check the config ``groups`` of ``cfg`` against ``reference`` (default: the repository's
    ``params.yaml``, skipped when absent): every reference key present, of the same kind (number,
    string, bool, list, mapping; a null reference takes anything), numbers finite, numeric list
    entries numbers, and keys matching :data:`POSITIVE_KEY_PATTERN` > 0. Keys the reference does
    not have are left to the code that reads them; ``regime`` selects the reference's view (as
    :func:`load_params`). Raises :class:`ConfigError` naming the file and the key."""
    if reference is None:
        reference = REPO_ROOT / "params.yaml"
        if not reference.is_file():
            return
    ref = load_params(reference, regime) if isinstance(reference, Path | str) else reference
    file = str(file)
    try:
        user = OmegaConf.to_container(cfg, resolve=True)
    except OmegaConfBaseException as exc:
        raise ConfigError(f"{file}: cannot resolve an interpolation ({exc})") from None
    ref_raw = OmegaConf.to_container(ref, resolve=True)
    for group in groups:
        if group not in ref_raw:
            continue
        if group not in user:
            raise ConfigError(f"{file}: config group '{group}' is missing")
        # a regime view's cell is the file's cells.<regime>: name the key as the file spells it
        name = f"cells.{user['regime']}" if group == "cell" and "regime" in user else group
        _check_node(user[group], ref_raw[group], name, file)


def get(cfg: DictConfig, key: str, kind: type | tuple[type, ...] | None = None) -> Any:
    """Value at dotted ``key``; raises :class:`ConfigError` naming the key if missing/mistyped."""
    value = OmegaConf.select(cfg, key, throw_on_missing=False)
    if value is None:
        raise ConfigError(f"config key '{key}' is missing")
    if isinstance(value, DictConfig | list) or OmegaConf.is_list(value):
        value = OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value
    if kind is not None:
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            names = " or ".join(k.__name__ for k in kinds)
            raise ConfigError(
                f"config key '{key}' must be {names}, got {type(value).__name__} {value!r}"
            )
    return value


def get_int(cfg: DictConfig, key: str, minimum: int | None = None) -> int:
    value = get(cfg, key, int)
    if minimum is not None and value < minimum:
        raise ConfigError(f"config key '{key}' must be >= {minimum}, got {value}")
    return value


def get_float(
    cfg: DictConfig, key: str, minimum: float | None = None, maximum: float | None = None
) -> float:
    value = get(cfg, key, float)
    if minimum is not None and value < minimum:
        raise ConfigError(f"config key '{key}' must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ConfigError(f"config key '{key}' must be <= {maximum}, got {value}")
    return value


def settings(cfg: Any, key: str, cls: type[T], **extra: Any) -> T:
    """The settings dataclass ``cls`` built from the config group at dotted ``key`` of ``cfg``
    (a composed config or a plain mapping), plus ``extra`` fields given by the caller (values
    that live in another group, e.g. a seed). Every field must be present, of its annotated type
    (ints are accepted for floats; lists become tuples where the field says ``tuple``), and no
    other key may be. Raises :class:`ConfigError` naming the key; a ``ValueError`` of the
    dataclass's own checks (``__post_init__``) is re-raised as a ``ConfigError`` naming the group.
    """
    node = OmegaConf.select(OmegaConf.create(cfg) if isinstance(cfg, dict) else cfg, key)
    if node is None:
        raise ConfigError(f"config key '{key}' is missing")
    if not OmegaConf.is_dict(node):
        raise ConfigError(f"config key '{key}' must be a mapping")
    values = OmegaConf.to_container(node, resolve=True)
    schema = _schema(cls)
    name = key
    try:
        for name, value in {**values, **extra}.items():  # type: ignore[dict-item]
            schema = OmegaConf.merge(schema, {name: value})  # one key at a time: named on error
        name = key
        plain = OmegaConf.to_container(schema, throw_on_missing=True)
    except OmegaConfBaseException as exc:
        full = getattr(exc, "full_key", None)
        where = f"{key}.{full}" if full else (key if name == key else f"{key}.{name}")
        reason = str(exc).splitlines()[0]
        if type(exc).__name__ == "MissingMandatoryValue":
            reason = "missing"
        raise ConfigError(f"config key '{where}': {reason}") from None
    try:
        return _instantiate(cls, plain)  # type: ignore[arg-type]
    except ValueError as exc:
        raise ConfigError(f"config group '{key}': {exc}") from None


def _schema(cls: type) -> DictConfig:
    """The structured config of ``cls``, writable (a frozen dataclass gives read-only nodes, which
    a merge cannot fill), with its nested settings dataclasses in place (a nested field without a
    default is one missing node, which a merge would create read-only)."""
    node = OmegaConf.structured(cls)
    OmegaConf.set_readonly(node, False)
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            node[f.name] = _schema(hints[f.name])
            OmegaConf.set_readonly(node[f.name], False)
    return node


def _instantiate(cls: type[T], values: dict[str, Any]) -> T:
    """``cls(**values)`` with nested dataclasses built recursively and lists turned into tuples
    where the annotation says ``tuple`` (OmegaConf hands out lists)."""
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        value = values[f.name]
        kwargs[f.name] = _convert(hints[f.name], value)
    return cls(**kwargs)


def _convert(hint: Any, value: Any) -> Any:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        return value if value is None or len(options) != 1 else _convert(options[0], value)
    if dataclasses.is_dataclass(hint) and isinstance(value, dict):
        return _instantiate(hint, value)  # type: ignore[arg-type]
    if origin is tuple and isinstance(value, list):
        args = typing.get_args(hint)
        inner = args[0] if len(args) == 2 and args[1] is Ellipsis else None
        return tuple(_convert(inner, v) if inner is not None else v for v in value)
    return value


def main() -> None:
    """``python -m gompst.config [OVERRIDES...]``: rewrite params.yaml from conf/."""
    import sys

    write_params(REPO_ROOT / "params.yaml", sys.argv[1:])


if __name__ == "__main__":
    main()
