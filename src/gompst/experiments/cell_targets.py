"""Calibration targets of a virtual-cell regime: the paper's observations of its gripper under
known motions (its baselines), measured in the cell.

The targets (``results/cell/README.md``, R1-R3; R4 is the calibration of ``cell_calibration``):

* **R1** a static top-down hold of ``hold_s`` holds every mass of ``hold_masses`` in every one of
  ``randomised_cells`` randomised cells (the paper lifted 2.0 kg during data collection);
* **R2** J-GOMP's Table-1 plans, executed unchanged, drop each test mass in at least
  ``drop_at_least`` of the trials (paper Table 1: 0 % success at 1.3-1.7 kg);
* **R3** the same plans uniformly slowed to the paper's multimodal-to-J-GOMP duration ratio of
  the mass (``slow_ratios``; paper: multimodal GOMP-FIT held 60 of 60) hold in at least
  ``hold_at_least`` of the trials.

Nothing here knows a GOMP-ST outcome: the only motions are J-GOMP's (which ignores suction) and
their uniform time scalings. Trials use their own seeds (``seed``), not the evaluation's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gompst.config import ConfigError, get, get_float, get_int
from gompst.experiments.batch import Row

TARGETS = ("R1", "R2", "R3")


@dataclass(frozen=True)
class TargetSettings:
    """``experiment.cell_targets``: trials per (problem, mass, speed), seeds, the static hold
    (s, masses, randomised cells), the paper's slow-down ratio per test mass and the thresholds."""

    trials: int
    seed: int
    hold_s: float
    hold_masses_kg: tuple[float, ...]
    randomised_cells: int
    slow_ratios: dict[float, float]
    drop_at_least: float
    hold_at_least: float

    @classmethod
    def from_config(cls, cfg: Any) -> TargetSettings:
        """From the composed parameters (key ``experiment.cell_targets``); errors name the key."""
        key = "experiment.cell_targets"
        ratios_raw = get(cfg, f"{key}.slow_ratios", dict)
        ratios: dict[float, float] = {}
        for mass, ratio in ratios_raw.items():
            try:
                m, r = float(mass), float(ratio)
            except (TypeError, ValueError):
                raise ConfigError(
                    f"config key '{key}.slow_ratios' must map masses to numbers, got "
                    f"{mass}: {ratio}"
                ) from None
            if not (m > 0 and r >= 1.0):
                raise ConfigError(
                    f"config key '{key}.slow_ratios': need mass > 0, ratio >= 1, got {m}: {r}"
                )
            ratios[m] = r
        if not ratios:
            raise ConfigError(f"config key '{key}.slow_ratios' is empty")
        masses = tuple(float(m) for m in get(cfg, f"{key}.hold_masses_kg", list))
        if not masses or min(masses) <= 0:
            raise ConfigError(f"config key '{key}.hold_masses_kg' must be positive masses")
        return cls(
            trials=get_int(cfg, f"{key}.trials", minimum=1),
            seed=get_int(cfg, f"{key}.seed", minimum=0),
            hold_s=get_float(cfg, f"{key}.hold_s", minimum=1e-3),
            hold_masses_kg=masses,
            randomised_cells=get_int(cfg, f"{key}.randomised_cells", minimum=1),
            slow_ratios=ratios,
            drop_at_least=get_float(cfg, f"{key}.drop_at_least", 0.0, 1.0),
            hold_at_least=get_float(cfg, f"{key}.hold_at_least", 0.0, 1.0),
        )


@dataclass(frozen=True)
class TargetTask:
    """One run: a static ``hold`` of ``mass_kg`` in randomised cell ``trial``, or a ``transport``
    of ``problem``'s J-GOMP plan slowed by ``factor`` (1 = as planned), trial ``trial``."""

    kind: str
    mass_kg: float
    trial: int
    problem: str = ""
    factor: float = 1.0


@dataclass(frozen=True)
class TargetContext:
    """Picklable worker context: plain parameters (one regime's view), the J-GOMP trajectory of
    every problem (:class:`gompst.planner.trajectory.Trajectory`) and the settings."""

    params: dict[str, Any]
    trajectories: dict[str, Any]
    settings: TargetSettings


def target_tasks(problems: Sequence[str], settings: TargetSettings) -> list[TargetTask]:
    """Every run of R1-R3, in a fixed order."""
    tasks = [
        TargetTask("hold", m, k)
        for m in settings.hold_masses_kg
        for k in range(settings.randomised_cells)
    ]
    for problem in problems:
        for mass, ratio in sorted(settings.slow_ratios.items()):
            for factor in (1.0, ratio):
                tasks += [
                    TargetTask("transport", mass, k, problem, factor)
                    for k in range(settings.trials)
                ]
    return tasks


def run_target_tasks(context: TargetContext, tasks: list[TargetTask]) -> list[Row]:
    """Worker: run ``tasks`` in the regime's cell; one row per task (an error becomes a row)."""
    from omegaconf import OmegaConf

    from gompst.cell.calibration import static_hold
    from gompst.cell.executor import Executor
    from gompst.cell.lift import LiftRunner
    from gompst.cell.params import CellParams
    from gompst.problem import load_problem
    from gompst.robot.model import load_robot_from_params

    cfg = OmegaConf.create(context.params)
    robot = load_robot_from_params(cfg)
    cell = CellParams.from_config(cfg.cell)
    runner = LiftRunner.from_params(robot, cfg)
    executors: dict[str, Executor] = {}
    seed = context.settings.seed
    rows = []
    for task in tasks:
        row: Row = {
            "kind": task.kind,
            "problem": task.problem,
            "mass_kg": task.mass_kg,
            "factor": task.factor,
            "trial": task.trial,
        }
        try:
            if task.kind == "hold":
                physics = cell.sample_trial(np.random.default_rng([seed, 1_000_000 + task.trial]))
                rec = static_hold(
                    runner, task.mass_kg, 0.0, context.settings.hold_s, physics, seed=task.trial
                )
                row.update(outcome="dropped" if rec.failed else "held", t_fail_s=rec.t_separation_s)
            else:
                if task.problem not in executors:
                    prob = load_problem(f"{get(cfg, 'paths.problems', str)}/{task.problem}.yaml")
                    executors[task.problem] = Executor(
                        robot,
                        cell,
                        prob.obstacles,
                        prob.footprint_m,
                        prob.density_kg_m3,
                        hold_s=cell.execute_hold_s,
                    )
                traj = context.trajectories[task.problem].time_scaled(task.factor)
                result, _ = executors[task.problem].run_trial(traj, task.mass_kg, task.trial, seed)
                row.update(outcome=result.outcome.value, t_fail_s=result.t_fail_s)
        except Exception as exc:  # a failed run is a row, never the end of the batch
            row.update(outcome="error", t_fail_s=None, reason=f"{type(exc).__name__}: {exc}")
        rows.append(row)
    return rows


def _fraction(rows: list[Row], outcome: str) -> dict[str, Any]:
    valid = [r for r in rows if r["outcome"] != "error"]
    hits = sum(r["outcome"] == outcome for r in valid)
    return {
        "trials": len(valid),
        outcome: hits,
        "fraction": None if not valid else round(hits / len(valid), 4),
        "errors": len(rows) - len(valid),
    }


def summarise_targets(rows: list[Row], settings: TargetSettings) -> dict[str, Any]:
    """R1-R3 from the rows: per mass the measured fraction, and whether each target is met."""
    holds = [r for r in rows if r["kind"] == "hold"]
    r1 = {
        str(m): _fraction([r for r in holds if r["mass_kg"] == m], "held")
        for m in settings.hold_masses_kg
    }
    r2, r3 = {}, {}
    for mass, ratio in sorted(settings.slow_ratios.items()):
        fast = [r for r in rows if r["kind"] == "transport" and r["mass_kg"] == mass]
        r2[str(mass)] = _fraction([r for r in fast if r["factor"] == 1.0], "dropped")
        r3[str(mass)] = {
            "factor": ratio,
            **_fraction([r for r in fast if r["factor"] == ratio], "held"),
        }

    def met(per_mass: Mapping[str, Any], at_least: float) -> bool:
        return all(
            v["fraction"] is not None and v["errors"] == 0 and v["fraction"] >= at_least - 1e-12
            for v in per_mass.values()
        )

    return {
        "R1": {
            "target": f"static top-down hold of {settings.hold_s:g} s holds in every one of "
            f"{settings.randomised_cells} randomised cells",
            "per_mass": r1,
            "met": met(r1, 1.0),
        },
        "R2": {
            "target": f"J-GOMP's plans drop >= {settings.drop_at_least:.0%} of trials per mass",
            "per_mass": r2,
            "met": met(r2, settings.drop_at_least),
        },
        "R3": {
            "target": "the same plans slowed to the paper's multimodal/J-GOMP ratio hold "
            f">= {settings.hold_at_least:.0%} of trials per mass",
            "per_mass": r3,
            "met": met(r3, settings.hold_at_least),
        },
    }


def targets_markdown(by_regime: Mapping[str, Mapping[str, Any]]) -> str:
    """A target × regime table from :func:`summarise_targets` outputs keyed by regime."""
    regimes = list(by_regime)
    lines = [
        "| target | " + " | ".join(f"`{r}`" for r in regimes) + " |",
        "|---|" + "---|" * len(regimes),
    ]
    for name in TARGETS:
        first = next(iter(by_regime.values()))[name]
        cells = []
        for regime in regimes:
            t = by_regime[regime][name]
            key = {"R1": "held", "R2": "dropped", "R3": "held"}[name]
            parts = []
            for mass, v in t["per_mass"].items():
                factor = f" ×{v['factor']:g}" if "factor" in v else ""
                parts.append(f"{float(mass):g} kg{factor}: {v[key]}/{v['trials']}")
            cells.append(("**met**" if t["met"] else "**missed**") + " — " + ", ".join(parts))
        lines.append(f"| {name}: {first['target']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
