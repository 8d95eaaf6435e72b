"""Per-cup lip state along one executed J-GOMP transport (the diagnosis in results/README.md).

    python benchmarks/tools/cup_states.py [--regime paper] [--problem transport_0.9m]
        [--mass 1.3] [--trial 0] [--every-ms 10]

Plans J-GOMP on the problem (as ``cell_targets`` does), runs one evaluation trial in the
regime's cell (the ``evaluate`` seeds: ``experiment.seed``, trial ``--trial``) with a read-only
observer, and prints every ``--every-ms`` the lip compression (mm), lip normal force (N), cup
vacuum (kPa gauge) and accumulated slip (mm) of each cup, then the first slip beyond the slip
limit and the first fully open cup (ms from the motion start).
"""

from __future__ import annotations

import argparse

import numpy as np

from gompst import config
from gompst.cell.executor import Executor
from gompst.cell.params import CellParams
from gompst.config import REPO_ROOT, get, load_params
from gompst.planner import PlannerSettings, PlanRequest, plan
from gompst.problem import load_problem
from gompst.robot.model import ObjectSettings, load_robot_from_params


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--regime", default="headline")
    ap.add_argument("--problem", default="transport_0.9m")
    ap.add_argument("--mass", type=float, default=1.3)
    ap.add_argument("--trial", type=int, default=0)
    ap.add_argument("--every-ms", type=int, default=10)
    args = ap.parse_args()
    params = load_params(REPO_ROOT / "params.yaml", regime=args.regime)
    robot = load_robot_from_params(params)
    problem = load_problem(REPO_ROOT / get(params, "paths.problems", str) / f"{args.problem}.yaml")
    block_kg = config.settings(params, "object", ObjectSettings).default_mass_kg
    result = plan(
        PlanRequest(problem=problem, planner="jgomp", mass_kg=block_kg),
        robot,
        config.settings(params, "planner", PlannerSettings),
    )
    cell = CellParams.from_config(params.cell)
    executor = Executor(robot, cell, problem.obstacles, problem.footprint_m,
                        problem.density_kg_m3, hold_s=cell.execute_hold_s)  # fmt: skip
    steps: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def observe(t, _data, state) -> None:
        steps.append((t, state.compression.copy(), state.normal_force.copy(),
                      cell.p_atm_kpa * 1e3 - state.p_cup, state.slip.copy(),
                      state.leak_area.copy()))  # fmt: skip

    seed = get(params, "experiment.seed", int)
    res, rec = executor.run_trial(
        result.trajectory, args.mass, args.trial, seed, keep_record=True, observer=observe
    )
    t0 = rec.motion_start_s
    print(
        f"{args.problem} J-GOMP {result.motion_time_s:.3f} s, {args.mass} kg, regime "
        f"{params.regime}, trial {args.trial}: {res.outcome.value}, t_fail {res.t_fail_s}"
    )
    print("t [ms] | compression [mm] | N [N] | cup vacuum [kPa] | slip [mm]")
    first_slip = first_open = None
    slip_limit = cell.slip_limit_mm * 1e-3
    for t, comp, n, vac, slip, leak in steps:
        ms = round(1e3 * (t - t0))
        mag = np.hypot(slip[:, 0], slip[:, 1])
        if ms >= 0 and first_slip is None and (mag > slip_limit).any():
            first_slip = ms
        if ms >= 0 and first_open is None and (leak >= cell.max_leak_mm2 * 1e-6 - 1e-15).any():
            first_open = ms
        if (
            0 <= ms <= 1e3 * (res.t_fail_s or rec.motion_end_s - t0) + 20
            and ms % args.every_ms == 0
        ):
            print(f"{ms:6d} | {np.round(1e3 * comp, 2)} | {np.round(n, 1)} | "
                  f"{np.round(vac / 1e3, 1)} | {np.round(1e3 * mag, 2)}")  # fmt: skip
    print(
        f"first slip past the {cell.slip_limit_mm} mm limit: {first_slip} ms; "
        f"first cup fully open: {first_open} ms"
    )


if __name__ == "__main__":
    main()
