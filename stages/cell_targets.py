"""DVC stage ``cell_targets``: the regime's calibration targets R1-R3 (the paper's baselines).

    python stages/cell_targets.py --regime paper

Plans J-GOMP on every problem of ``experiment.problems`` (suction-blind, so the plans do not
depend on the regime), executes them unchanged and uniformly slowed in the regime's cell and holds
the block statically in randomised cells (:mod:`gompst.experiments.cell_targets`). Writes
``<paths.results>/cell/targets.json`` (per target and mass the measured fraction and whether it
is met, plus every run) and ``targets.md``.
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import logging
import sys
import time
from pathlib import Path

from omegaconf import OmegaConf

from gompst import config
from gompst.config import HEADLINE, get, get_int, load_params
from gompst.experiments.batch import backend_from_config, run_chunks
from gompst.experiments.cell_targets import (
    TargetContext,
    TargetSettings,
    run_target_tasks,
    summarise_targets,
    target_tasks,
    targets_markdown,
)
from gompst.io import atomic_write_json, atomic_write_text
from gompst.planner import PlannerSettings, PlanRequest, plan
from gompst.problem import load_problem
from gompst.robot.model import ObjectSettings, load_robot_from_params

log = logging.getLogger("stages.cell_targets")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml", help="composed parameter file")
    parser.add_argument(
        "--regime", default=HEADLINE, help="regime of experiment.regimes (default: headline)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    params = load_params(args.params, regime=args.regime)
    settings = TargetSettings.from_config(params)
    robot = load_robot_from_params(params)
    planner = config.settings(params, "planner", PlannerSettings)
    # the block held for J-GOMP's collision geometry (the planner's default before it took one)
    block_kg = config.settings(params, "object", ObjectSettings).default_mass_kg
    problems = [str(p) for p in get(params, "experiment.problems", list)]
    trajectories = {}
    for name in problems:
        problem = load_problem(Path(get(params, "paths.problems", str)) / f"{name}.yaml")
        request = PlanRequest(problem=problem, planner="jgomp", mass_kg=block_kg)
        result = plan(request, robot, planner)
        if not result.feasible:
            raise SystemExit(f"J-GOMP found no plan for {name}: {result.reason}")
        trajectories[name] = result.trajectory
        log.info("J-GOMP %s: %.3f s", name, result.motion_time_s)
    context = TargetContext(
        OmegaConf.to_container(params, resolve=True),  # type: ignore[arg-type]
        trajectories,
        settings,
    )
    t0 = time.perf_counter()
    tasks = target_tasks(problems, settings)
    rows = run_chunks(
        run_target_tasks,
        context,
        tasks,
        desc=f"cell targets ({params.regime})",
        backend=backend_from_config(params, get_int(params, "experiment.workers", minimum=1)),
    )
    key = {(t.kind, t.problem, t.mass_kg, t.factor, t.trial): i for i, t in enumerate(tasks)}
    rows.sort(key=lambda r: key[(r["kind"], r["problem"], r["mass_kg"], r["factor"], r["trial"])])
    summary = summarise_targets(rows, settings)
    out = Path(get(params, "paths.results", str)) / "cell"
    report = {
        "regime": params.regime,
        "command": f"python stages/cell_targets.py --regime {params.regime}",
        "jgomp_motion_time_s": {n: round(t.motion_time_s, 4) for n, t in trajectories.items()},
        "targets": summary,
        "runs": rows,
        "wall_time_s": round(time.perf_counter() - t0, 1),
    }
    atomic_write_json(out / "targets.json", report)
    atomic_write_text(out / "targets.md", targets_markdown({params.regime: summary}))
    for name, t in summary.items():
        log.info("%s %s: %s", name, "met" if t["met"] else "MISSED", t["per_mass"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
