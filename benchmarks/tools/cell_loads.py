"""The explanatory figures of results/cell/README.md that no stage writes, recomputed.

    python benchmarks/tools/cell_loads.py [--skip-runs]

Writes ``results/cell/loads.json`` (small, rounded, sorted keys, no timestamps), which the
README quotes with ``<!-- fig json:cell/loads.json:… -->`` markers:

- ``jgomp``: J-GOMP's plan of every problem of ``experiment.problems``, planned as
  ``stages/cell_targets.py`` plans it (suction-blind, so the same in both regimes), sampled like
  the robot's setpoint stream (:func:`gompst.robot.interpolation.stream_of`, every physics step
  ``cell.timestep_s``): the largest tilt of the tool axis from straight down (``max_tilt_deg``),
  the planned specific force at the tool (:func:`gompst.robot.specific_force.specific_force`)
  ``at_0.1s`` as its normal part (pulling the block off the cups, ``−s_z``) and its shear part
  (``‖s_xy‖``), and the quasi-static Coulomb demand: the least total suction force that holds a
  rigid block of mass ``m`` on the path, ``max_t m·(−s_z + ‖s_xy‖/μ)`` (N) at the paper cell's
  nominal kinetic μ, ``demand_n`` per mass of ``experiment.cell_targets.slow_ratios`` at
  factor 1 (R2, as planned) and slowed by the mass's ratio (R3).
- ``coulomb_window``: in that budget, R2 (J-GOMP drops 1.3 kg on every problem) needs a suction
  force below the smallest 1.3 kg demand at factor 1 and R3 (1.7 kg held on every slowed plan)
  one above the largest slowed 1.7 kg demand: ``width_n`` is the difference (negative: no
  window).
- ``static_budget``: per regime, the nominal cell's static cup vacuum (top-down 1.3 kg hold of
  ``results/<regime>/cell/calibration.json``) times the four cups' effective area (the
  ``gripper`` datasheet): the total suction force, its ratio to the weights of 1.3 and 2.2 kg,
  the top-down lateral limit ``μ(F − m g)/m`` of 1.3 kg, the force above 1.3 kg's weight, and
  the lip compression ``(F − m g)/(4 k_axial)`` a resting top-down 2.0 kg block leaves, and the
  spread of the total suction force over the 12 randomised cells of ``property_6_seeds`` (their
  static manifold vacuum, max − min, times the four cups' area).
- ``pure_coulomb_targets`` (skipped with ``--skip-runs``, then kept from the existing file): the
  paper cell's targets R1-R3 measured as ``stages/cell_targets.py`` measures them (same tasks and
  seeds, one process) but with ``cells.paper.cup.static_friction_ratio: 1.0``.
- ``unsaturated_fastest_lift``: in the strong cell, the top-down 1.3 kg lift at a = 25 m/s²,
  j = 1000 m/s³ (the fastest that does not saturate the wrist torques) in the randomised trials
  of seeds 0-2: whether each failed and its saturated physics steps.

Takes a few minutes (the pure-Coulomb targets run 152 simulations); nothing else reads the file.
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import copy
import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from gompst import config
from gompst.config import REPO_ROOT, get, load_params
from gompst.io import atomic_write_text
from gompst.planner import PlannerSettings, PlanRequest, plan
from gompst.problem import load_problem
from gompst.robot.interpolation import stream_of
from gompst.robot.model import ObjectSettings, load_robot_from_params
from gompst.robot.specific_force import specific_force

OUT = REPO_ROOT / "results" / "cell" / "loads.json"
AT_S = 0.1  # the instant of J-GOMP's lift-off quoted in the README
FAST_UNSATURATED = (25.0, 1000.0)  # a_max m/s², j_max m/s³
UNSATURATED_SEEDS = (0, 1, 2)


def _r(x: float, digits: int = 2) -> float:
    return round(float(x), digits)


def jgomp_plans(params) -> dict[str, Any]:
    """J-GOMP's trajectory per problem, as ``stages/cell_targets.py`` plans it."""
    robot = load_robot_from_params(params)
    planner = config.settings(params, "planner", PlannerSettings)
    block_kg = config.settings(params, "object", ObjectSettings).default_mass_kg
    out = {}
    for name in [str(p) for p in get(params, "experiment.problems", list)]:
        problem = load_problem(Path(get(params, "paths.problems", str)) / f"{name}.yaml")
        result = plan(
            PlanRequest(problem=problem, planner="jgomp", mass_kg=block_kg), robot, planner
        )
        if not result.feasible:
            raise SystemExit(f"J-GOMP found no plan for {name}: {result.reason}")
        out[name] = result.trajectory
    return out


def loads(params, trajectories) -> dict[str, Any]:
    robot = load_robot_from_params(params)
    dt = float(get(params, "cell.timestep_s", float))
    mu = float(get(params, "cell.cup.friction_mu.nominal", float))
    ratios = {
        float(m): float(r)
        for m, r in get(params, "experiment.cell_targets.slow_ratios", dict).items()
    }
    data = robot.new_data()
    plans = {}
    for name, traj in trajectories.items():
        entry: dict[str, Any] = {"motion_time_s": _r(traj.motion_time_s, 3)}
        demand = {}
        for factor_key in ("1", "slowed"):
            for mass, ratio in sorted(ratios.items()):
                factor = 1.0 if factor_key == "1" else ratio
                scaled = traj.time_scaled(factor)
                t, q, qd, qdd = stream_of(scaled.t_step_s, scaled.q, scaled.qd, scaled.qdd, dt)
                s = specific_force(robot, q, qd, qdd)
                normal, shear = -s[:, 2], np.linalg.norm(s[:, :2], axis=1)
                demand.setdefault(f"{mass:g}", {})[factor_key] = _r(
                    mass * np.max(normal + shear / mu)
                )
                if factor == 1.0 and mass == min(ratios):
                    tilt = [
                        np.degrees(
                            np.arccos(np.clip(-robot.tool_pose(qi, data).rotation[2, 2], -1, 1))
                        )
                        for qi in q
                    ]
                    i = int(np.argmin(np.abs(t - AT_S)))
                    entry["max_tilt_deg"] = _r(max(tilt), 1)
                    entry["at_0.1s"] = {
                        "normal_m_s2": _r(normal[i], 1),
                        "shear_m_s2": _r(shear[i], 1),
                    }
        entry["demand_n"] = demand
        plans[name] = entry
    light, heavy = f"{min(ratios):g}", f"{max(ratios):g}"
    breaks_below = min(p["demand_n"][light]["1"] for p in plans.values())
    holds_above = max(p["demand_n"][heavy]["slowed"] for p in plans.values())
    return {
        "mu": mu,
        "jgomp": plans,
        "coulomb_window": {
            "r2_mass_kg": float(light),
            "r2_breaks_below_n": breaks_below,
            "r3_mass_kg": float(heavy),
            "r3_holds_above_n": holds_above,
            "width_n": _r(breaks_below - holds_above),
        },
    }


def static_budget(regime: str) -> dict[str, Any]:
    params = load_params(REPO_ROOT / "params.yaml", regime=regime)
    g = float(get(params, "cell.gravity_m_s2", float))
    mu = float(get(params, "cell.cup.friction_mu.nominal", float))
    k_axial = float(get(params, "cell.cup.axial_stiffness_n_m.nominal", float))
    d_eff = float(get(params, "gripper.cup_effective_diameter_m", float))
    calib = json.loads((REPO_ROOT / "results" / regime / "cell" / "calibration.json").read_text())
    (hold,) = [
        r
        for r in calib["property_1_static_hold"]["runs"]
        if r["mass_kg"] == 1.3 and r["angle_deg"] == 0.0
    ]
    vacuum_kpa = float(hold["end_cup_vacuum_kpa"])
    area = np.pi * d_eff**2 / 4
    per_cup = vacuum_kpa * 1e3 * area
    total = 4 * per_cup
    spread = calib["property_6_seeds"]["static_manifold_vacuum_kpa"]
    return {
        "cup_vacuum_kpa": _r(vacuum_kpa, 1),
        "per_cup_n": _r(per_cup, 1),
        "total_n": _r(total, 1),
        "weights": {f"{m:g}": _r(total / (m * g), 2) for m in (1.3, 2.2)},
        "lateral_limit_1.3kg_m_s2": _r(mu * (total - 1.3 * g) / 1.3, 1),
        "above_1.3kg_weight_n": _r(total - 1.3 * g, 1),
        "resting_compression_2kg_mm": _r(1e3 * (total - 2.0 * g) / (4 * k_axial), 2),
        "weight_1.3kg_n": _r(1.3 * g, 1),
        "randomised_spread_n": _r(4 * area * 1e3 * (max(spread) - min(spread)), 2),
    }


def pure_coulomb_targets(trajectories) -> dict[str, Any]:
    """The paper cell's R1-R3 with static friction equal to kinetic (one process)."""
    from gompst.experiments.cell_targets import (
        TargetContext,
        TargetSettings,
        run_target_tasks,
        summarise_targets,
        target_tasks,
    )

    raw = OmegaConf.to_container(OmegaConf.load(REPO_ROOT / "params.yaml"))
    raw = copy.deepcopy(raw)
    raw["cells"]["paper"]["cup"]["static_friction_ratio"] = 1.0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "params.yaml"
        path.write_text(OmegaConf.to_yaml(OmegaConf.create(raw)), encoding="utf-8")
        params = load_params(path, regime="paper")
    settings = TargetSettings.from_config(params)
    problems = [str(p) for p in get(params, "experiment.problems", list)]
    context = TargetContext(
        OmegaConf.to_container(params, resolve=True),  # type: ignore[arg-type]
        trajectories,
        settings,
    )
    rows = run_target_tasks(context, target_tasks(problems, settings))
    summary = summarise_targets(rows, settings)
    return {
        "static_friction_ratio": 1.0,
        "targets": {
            name: {
                "met": bool(t["met"]),
                "per_mass": {
                    m: {k: v for k, v in c.items() if k != "fraction"}
                    for m, c in t["per_mass"].items()
                },
            }
            for name, t in summary.items()
        },
    }


def unsaturated_fastest_lift() -> dict[str, Any]:
    from gompst.cell.lift import LiftRequest, LiftRunner

    params = load_params(REPO_ROOT / "params.yaml", regime="strong")
    runner = LiftRunner.from_params(load_robot_from_params(params), params)
    a, j = FAST_UNSATURATED
    results = [runner.run(LiftRequest(1.3, 0.0, a, j, seed)) for seed in UNSATURATED_SEEDS]
    return {
        "regime": "strong",
        "mass_kg": 1.3,
        "angle_deg": 0.0,
        "a_max": a,
        "j_max": j,
        "seeds": list(UNSATURATED_SEEDS),
        "failed": [bool(r.failed) for r in results],
        "saturated_steps": [int(r.saturated_steps) for r in results],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--skip-runs",
        action="store_true",
        help="keep pure_coulomb_targets and unsaturated_fastest_lift of the existing file",
    )
    args = parser.parse_args(argv)
    params = load_params(REPO_ROOT / "params.yaml", regime="paper")
    trajectories = jgomp_plans(params)
    report: dict[str, Any] = {"command": "python benchmarks/tools/cell_loads.py"}
    report.update(loads(params, trajectories))
    report["static_budget"] = {r: static_budget(r) for r in ("paper", "strong")}
    if args.skip_runs:
        old = json.loads(OUT.read_text(encoding="utf-8"))
        for key in ("pure_coulomb_targets", "unsaturated_fastest_lift"):
            report[key] = old[key]
    else:
        report["pure_coulomb_targets"] = pure_coulomb_targets(trajectories)
        report["unsaturated_fastest_lift"] = unsaturated_fastest_lift()
    atomic_write_text(OUT, json.dumps(report, indent=2, sort_keys=True) + "\n")
    print(json.dumps(report, indent=2, sort_keys=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
