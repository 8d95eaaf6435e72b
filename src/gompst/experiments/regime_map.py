"""The regime map: where learning the suction constraint pays off.

The virtual cell is moved in ``levels`` equal steps from one regime's cell to another's (every
numeric value that differs between the two, e.g. the ejector vacuum, the seal leak, the seal
limit and the static friction, interpolated linearly: :func:`interpolate_cell`). At each level
the whole chain runs at a reduced, stated scale (``experiment.regime_map.overrides``): collect →
ingest → label → train g_θ (h = 6) → analytic → plan → evaluate → report, through the same stage
scripts as the pipeline (:func:`level_params` writes the level's parameters). The map is the
success rate and the motion time relative to J-GOMP of each method against the level's static
vacuum, the level the pressure sensor read at rest in the level's own logs
(:func:`level_summary`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import pandas as pd

from gompst.config import ConfigError, get, get_int
from gompst.experiments.cases import Variant
from gompst.experiments.report import with_time_ratio

MAP_COLUMNS = (
    "level",
    "t",
    "static_vacuum_kpa",
    "method",
    "h",
    "d_safe",
    "label",
    "trials",
    "successes",
    "success_rate",
    "motion_time_s",
    "time_ratio_to_jgomp",
)


def interpolate_cell(a: Any, b: Any, t: float, key: str = "cell") -> Any:
    """The cell ``(1 − t)·a + t·b``: numbers (and lists of numbers) interpolated, everything else
    equal in both (raises :class:`ConfigError` naming the key where they differ otherwise)."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        if set(a) != set(b):
            raise ConfigError(f"{key}: the two cells have different keys {sorted(set(a) ^ set(b))}")
        return {k: interpolate_cell(a[k], b[k], t, f"{key}.{k}") for k in a}
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            raise ConfigError(f"{key}: lists of different lengths {a} / {b}")
        return [
            interpolate_cell(x, y, t, f"{key}[{i}]")
            for i, (x, y) in enumerate(zip(a, b, strict=True))
        ]
    if isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or isinstance(b, str):
        if a != b:
            raise ConfigError(f"{key}: cannot interpolate {a!r} and {b!r}")
        return a
    if isinstance(a, int) and isinstance(b, int):
        if a != b:
            raise ConfigError(f"{key}: integers {a} and {b} differ (cannot interpolate)")
        return a
    if isinstance(a, int | float) and isinstance(b, int | float):
        return a if a == b else float(a + t * (b - a))
    if a != b:
        raise ConfigError(f"{key}: cannot interpolate {a!r} and {b!r}")
    return a


def _merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


@dataclass(frozen=True)
class RegimeMapSettings:
    """``experiment.regime_map``: from/to regimes, number of levels (≥ 2, ends included) and the
    reduced scale of each level's chain (a mapping merged over the composed parameters)."""

    source: str
    target: str
    levels: int
    overrides: dict[str, Any]

    @classmethod
    def from_config(cls, cfg: Any) -> RegimeMapSettings:
        key = "experiment.regime_map"
        source, target = get(cfg, f"{key}.from", str), get(cfg, f"{key}.to", str)
        cells = get(cfg, "cells", dict)
        for name in (source, target):
            if name not in cells:
                raise ConfigError(f"config key '{key}': regime '{name}' has no cell in 'cells'")
        levels = get_int(cfg, f"{key}.levels", minimum=2)
        return cls(source, target, levels, dict(get(cfg, f"{key}.overrides", dict)))

    def fractions(self) -> list[float]:
        return [k / (self.levels - 1) for k in range(self.levels)]


def level_name(k: int) -> str:
    return f"level{k}"


def level_params(raw: Mapping[str, Any], settings: RegimeMapSettings, k: int, root: str) -> dict:
    """The parameters of level ``k``: ``raw`` (all regimes, as composed) with the one cell
    ``cells.level<k>`` interpolated at ``t = k / (levels − 1)``, the reduced scale merged in, and
    the level's folders under ``root/level<k>/`` (results too: they are working files here)."""
    cells = raw["cells"]
    t = settings.fractions()[k]
    name = level_name(k)
    out = copy.deepcopy(dict(raw))
    out["cells"] = {name: interpolate_cell(cells[settings.source], cells[settings.target], t)}
    out = _merge(out, settings.overrides)
    out["experiment"] = {**out["experiment"], "regimes": [name]}
    paths = {}
    for key, value in out["paths"].items():
        if isinstance(value, str) and "{regime}" in value:
            rest = value.split("{regime}", 1)[1].lstrip("/")
            value = f"{root}/{{regime}}/{rest}" if rest else f"{root}/{{regime}}/results"
        paths[key] = value
    out["paths"] = paths
    out["ingest"] = {**out["ingest"], "raw_roots": [paths["raw"]]}
    return out


def level_summary(
    level: int, t: float, static_vacuum_kpa: float, table1: pd.DataFrame
) -> pd.DataFrame:
    """Per method of a level's Table 1 (long form, ``table1.csv``): trials, successes, success
    rate, mean motion time over masses and its mean ratio to J-GOMP's motion time per mass."""
    for col in ("method", "h", "d_safe", "mass_kg", "trials", "successes", "motion_time_s"):
        if col not in table1.columns:
            raise ValueError(f"table1.csv: column '{col}' is missing")
    df = with_time_ratio(table1)
    rows = []
    for (method, h, d_safe), g in df.groupby(["method", "h", "d_safe"], dropna=False, sort=False):
        trials, succ = int(g["trials"].sum()), int(g["successes"].sum())
        gompst = method == "gompst"
        variant = Variant(method, int(h) if gompst else None, float(d_safe) if gompst else None)
        rows.append(
            {
                "level": level,
                "t": t,
                "static_vacuum_kpa": static_vacuum_kpa,
                "method": method,
                "h": h,
                "d_safe": d_safe,
                "label": variant.label,
                "trials": trials,
                "successes": succ,
                "success_rate": succ / trials if trials else math.nan,
                "motion_time_s": float(g["motion_time_s"].mean()),
                "time_ratio_to_jgomp": float(g["time_ratio_to_jgomp"].mean()),
            }
        )
    return pd.DataFrame(rows, columns=list(MAP_COLUMNS))


def concat_levels(levels: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """All levels' summaries in one table, in level order."""
    if not levels:
        raise ValueError("the regime map has no level")
    return pd.concat(levels, ignore_index=True).sort_values(["level", "label"], kind="stable")


def regime_map_markdown(table: pd.DataFrame) -> str:
    """The map as a Markdown table: one row per level (static vacuum), per method its success
    rate and motion time relative to J-GOMP."""
    labels = list(dict.fromkeys(table.sort_values("label")["label"]))
    head = ["level", "static vacuum [kPa]", *labels]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for level, g in table.groupby("level", sort=True):
        cells = []
        for label in labels:
            row = g[g["label"] == label]
            if row.empty:
                cells.append("n/a")
                continue
            r = row.iloc[0]
            rate = (
                "n/a"
                if not math.isfinite(r["success_rate"])
                else f"{100 * r['success_rate']:.0f} %"
            )
            ratio = r["time_ratio_to_jgomp"]
            cells.append(f"{rate}, {ratio:.2f}×" if math.isfinite(ratio) else f"{rate}, n/a")
        vac = g["static_vacuum_kpa"].iloc[0]
        lines.append(
            f"| {int(level)} (t = {g['t'].iloc[0]:.2f}) | {vac:.1f} | " + " | ".join(cells) + " |"
        )
    lines += ["", "Each cell: transport success rate, mean motion time / J-GOMP's."]
    return "\n".join(lines) + "\n"
