"""The experiment's cases: which plans to compute and which executions to run (paper Table 1).

A *variant* is one column of Table 1: a planner preset and, for GOMP-ST, the history length ``h``
and the threshold ``d_safe``. A *plan case* is one trajectory to compute (variant × problem ×
planning mass); an *evaluation case* is one row-cell entry to execute in the virtual cell
(variant × problem × block mass), which points at the plan case whose trajectory it executes.
J-GOMP and ``uod-toppra`` do not use the mass, so one plan per problem is executed with every
mass.

Everything here is pure and deterministic: the cases follow from the ``experiment`` block of
``params.yaml`` (see ``conf/experiment/paper.yaml``) plus ``planner.h`` / ``planner.d_safe``
(the headline GOMP-ST configuration, always a column, whose speedup over multimodal GOMP-FIT
Table 1 reports) and the ``paths`` block.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from gompst.config import ConfigError, get, get_float, get_int

METHODS = (
    "jgomp",
    "gompfit-unimodal",
    "gompfit-multimodal",
    "uod-toppra",
    "uod-toppra-multimodal",
    "gompst",
)
METHOD_LABELS = {
    "jgomp": "J-GOMP",
    "gompfit-unimodal": "GOMP-FIT unimodal",
    "gompfit-multimodal": "GOMP-FIT multimodal",
    "uod-toppra": "UOD + TOPP-RA",
    "uod-toppra-multimodal": "UOD + TOPP-RA multimodal",
    "gompst": "GOMP-ST",
}
#: The baselines ``experiment.baselines`` may list (every method but GOMP-ST's variants).
BASELINES = tuple(m for m in METHODS if m != "gompst")
# Presets whose constraints do not involve the carried mass: planned once per problem (the
# held block's geometry is that of ``geometry_mass_kg``).
MASS_INDEPENDENT = frozenset({"jgomp", "uod-toppra"})


@dataclass(frozen=True, order=True)
class Variant:
    """One column of Table 1. ``h`` and ``d_safe`` are set for GOMP-ST only."""

    method: str
    h: int | None = None
    d_safe: float | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(f"unknown planner method {self.method!r}; expected one of {METHODS}")
        if self.method == "gompst":
            if self.h is None or self.d_safe is None:
                raise ConfigError("a GOMP-ST variant needs both 'h' and 'd_safe'")
            if self.h < 1:
                raise ConfigError(f"GOMP-ST variant 'h' must be >= 1, got {self.h}")
            if not 0.0 < self.d_safe < 1.0:
                raise ConfigError(f"GOMP-ST variant 'd_safe' must be in (0, 1), got {self.d_safe}")
        elif self.h is not None or self.d_safe is not None:
            raise ConfigError(f"'h' and 'd_safe' apply to GOMP-ST only, not to {self.method}")

    @property
    def key(self) -> str:
        """File-name-safe identifier, e.g. ``jgomp`` or ``gompst-h6-d0.50``."""
        if self.method == "gompst":
            return f"gompst-h{self.h}-d{self.d_safe:.2f}"
        return self.method

    @property
    def label(self) -> str:
        """Human-readable column name, e.g. ``GOMP-ST (6, 0.50)``."""
        if self.method == "gompst":
            return f"GOMP-ST ({self.h}, {self.d_safe:.2f})"
        return METHOD_LABELS[self.method]

    @property
    def uses_mass(self) -> bool:
        return self.method not in MASS_INDEPENDENT


@dataclass(frozen=True)
class PlanCase:
    """One trajectory to compute. ``mass_kg`` is None for mass-independent presets.

    ``kind`` is ``"table"`` (Table 1) or ``"grid"`` (the suction-grid figure).
    """

    variant: Variant
    problem: str
    mass_kg: float | None
    kind: str = "table"

    @property
    def plan_id(self) -> str:
        mass = "any" if self.mass_kg is None else f"{self.mass_kg:.3f}"
        return f"{self.kind}__{self.variant.key}__{self.problem}__m{mass}"

    def trajectory_path(self, plans_dir: Path | str) -> Path:
        """Where the plan stage writes this case's trajectory (``.npz``)."""
        return Path(plans_dir) / self.kind / f"{self.plan_id}.npz"


@dataclass(frozen=True)
class EvalCase:
    """One trajectory executed with one block mass; ``plan_id`` names the trajectory."""

    variant: Variant
    problem: str
    mass_kg: float
    plan_id: str

    def seed(self, base_seed: int) -> int:
        """Seed of this case's trials: a stable hash of the case and ``base_seed``.

        Independent of the order and number of the other cases, so adding a column or a mass
        never changes the randomisation of existing cells.
        """
        text = f"{base_seed}|{self.variant.key}|{self.problem}|{self.mass_kg:.6f}"
        return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") >> 1


@dataclass(frozen=True)
class ExperimentCases:
    """All cases of one experiment configuration."""

    variants: tuple[Variant, ...]
    headline: Variant
    masses_kg: tuple[float, ...]
    problems: tuple[str, ...]
    table_plans: tuple[PlanCase, ...]
    evaluations: tuple[EvalCase, ...]
    grid_plans: tuple[PlanCase, ...]


def _float_list(cfg: DictConfig, key: str, minimum: float = 0.0) -> tuple[float, ...]:
    values = get(cfg, key, list)
    out = []
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ConfigError(f"config key '{key}[{i}]' must be a number, got {v!r}")
        if v <= minimum:
            raise ConfigError(f"config key '{key}[{i}]' must be > {minimum}, got {v}")
        out.append(float(v))
    if not out:
        raise ConfigError(f"config key '{key}' must not be empty")
    if len(set(out)) != len(out):
        raise ConfigError(f"config key '{key}' has duplicate values {out}")
    return tuple(out)


def _str_list(cfg: DictConfig, key: str) -> tuple[str, ...]:
    values = get(cfg, key, list)
    if not values or not all(isinstance(v, str) and v for v in values):
        raise ConfigError(f"config key '{key}' must be a non-empty list of names, got {values!r}")
    if len(set(values)) != len(values):
        raise ConfigError(f"config key '{key}' has duplicate names {values}")
    return tuple(values)


def headline_variant(cfg: DictConfig) -> Variant:
    """The headline GOMP-ST configuration ``(planner.h, planner.d_safe)``."""
    return Variant(
        "gompst",
        get_int(cfg, "planner.h", minimum=1),
        get_float(cfg, "planner.d_safe", minimum=0.0, maximum=1.0),
    )


def table_variants(cfg: DictConfig) -> tuple[tuple[Variant, ...], Variant]:
    """Columns of Table 1 in the paper's order and the headline GOMP-ST variant.

    Baselines first (``experiment.baselines``), then the GOMP-ST variants sorted by (h, d_safe),
    the headline added if absent.
    """
    baselines = get(cfg, "experiment.baselines", list)
    variants: list[Variant] = []
    for i, name in enumerate(baselines):
        if name not in BASELINES:
            raise ConfigError(
                f"config key 'experiment.baselines[{i}]' must be one of {BASELINES}, got {name!r}"
            )
        variants.append(Variant(name))
    if len(set(variants)) != len(variants):
        raise ConfigError(f"config key 'experiment.baselines' has duplicates {baselines}")
    st: set[Variant] = set()
    for i, item in enumerate(get(cfg, "experiment.gompst_variants", list)):
        if not isinstance(item, dict) or set(item) != {"h", "d_safe"}:
            raise ConfigError(
                f"config key 'experiment.gompst_variants[{i}]' must be {{h, d_safe}}, got {item!r}"
            )
        h, d = item["h"], item["d_safe"]
        if isinstance(h, bool) or not isinstance(h, int):
            raise ConfigError(f"config key 'experiment.gompst_variants[{i}].h' must be int")
        if isinstance(d, bool) or not isinstance(d, int | float):
            raise ConfigError(f"config key 'experiment.gompst_variants[{i}].d_safe' must be float")
        st.add(Variant("gompst", h, round(float(d), 6)))
    headline = headline_variant(cfg)
    headline = Variant("gompst", headline.h, round(headline.d_safe, 6))
    st.add(headline)
    order = {m: i for i, m in enumerate(METHODS)}
    variants.sort(key=lambda v: order[v.method])
    variants.extend(sorted(st, key=lambda v: (v.h, v.d_safe)))
    return tuple(variants), headline


def build_cases(cfg: DictConfig) -> ExperimentCases:
    """All plan and evaluation cases of the configuration ``cfg`` (a loaded ``params.yaml``)."""
    variants, headline = table_variants(cfg)
    masses = _float_list(cfg, "experiment.masses_kg")
    problems = _str_list(cfg, "experiment.problems")
    plans: dict[str, PlanCase] = {}
    evaluations: list[EvalCase] = []
    for variant in variants:
        for problem in problems:
            for mass in masses:
                case = PlanCase(variant, problem, mass if variant.uses_mass else None, "table")
                plans.setdefault(case.plan_id, case)
                evaluations.append(EvalCase(variant, problem, mass, case.plan_id))
    grid_h = get_int(cfg, "experiment.grid.h", minimum=1)
    grid_d = _float_list(cfg, "experiment.grid.d_safe")
    if max(grid_d) >= 1.0:
        raise ConfigError(f"config key 'experiment.grid.d_safe' values must be < 1, got {grid_d}")
    grid_m = _float_list(cfg, "experiment.grid.masses_kg")
    grid_p = _str_list(cfg, "experiment.grid.problems")
    grid = tuple(
        PlanCase(Variant("gompst", grid_h, round(d, 6)), p, m, "grid")
        for p in grid_p
        for d in grid_d
        for m in grid_m
    )
    return ExperimentCases(
        variants=variants,
        headline=headline,
        masses_kg=masses,
        problems=problems,
        table_plans=tuple(plans.values()),
        evaluations=tuple(evaluations),
        grid_plans=grid,
    )


def problem_path(cfg: DictConfig, problem: str) -> Path:
    """The problem file of ``problem`` (``{paths.problems}/{problem}.yaml``)."""
    return Path(get(cfg, "paths.problems", str)) / f"{problem}.yaml"


def model_path(cfg: DictConfig, variant: Variant) -> Path | None:
    """The constraint model file a variant plans with (None for J-GOMP and ``uod-toppra``).

    GOMP-ST: the selected learned model of history ``h`` (``{paths.models}/h{h}/model.pt``, with
    its JSON card next to it); GOMP-FIT and ``uod-toppra-multimodal``: the analytic models file
    written by the ``analytic`` stage (``{paths.analytic}/analytic.json``, holding both the
    unimodal and multimodal fits).
    """
    if variant.method in ("jgomp", "uod-toppra"):
        return None
    if variant.method == "gompst":
        return Path(get(cfg, "paths.models", str)) / f"h{variant.h}" / "model.pt"
    return Path(get(cfg, "paths.analytic", str)) / "analytic.json"


def variant_record(variant: Variant) -> dict[str, Any]:
    """The variant's columns for the tables: ``method``, ``h``, ``d_safe`` (None if n/a)."""
    return {"method": variant.method, "h": variant.h, "d_safe": variant.d_safe}
