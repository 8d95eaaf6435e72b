"""DVC stage `evaluate`: execute every Table-1 trajectory in the virtual cell.

    python stages/evaluate.py

Reads params.yaml (experiment, cell, robot, gripper, object, paths) and the plan stage's
``{paths.plans}/table.csv`` + trajectories; each (trajectory, mass) is executed
``experiment.trials`` times with seeded per-trial randomisation. Writes
``{paths.evaluation}/trials.csv`` (one row per trial) and ``{paths.evaluation}/summary.json``.
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import logging
import time
from pathlib import Path

import pandas as pd

from gompst.config import HEADLINE, get, get_int, load_params
from gompst.experiments.batch import write_table
from gompst.experiments.cases import build_cases
from gompst.experiments.evaluate import evaluate_all, evaluation_tasks
from gompst.io import atomic_write_json

logger = logging.getLogger("stages.evaluate")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument(
        "--regime", default=HEADLINE, help="regime of experiment.regimes (default: headline)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    start = time.perf_counter()
    cfg = load_params(args.params, regime=args.regime)
    cases = build_cases(cfg)
    plans = pd.read_csv(Path(get(cfg, "paths.plans", str)) / "table.csv")
    tasks = evaluation_tasks(cases.evaluations, plans)
    trials = get_int(cfg, "experiment.trials", minimum=1)
    workers = get_int(cfg, "experiment.workers", minimum=1)
    seed = get_int(cfg, "experiment.seed")
    logger.info(
        "executing %d trajectories x %d trials on %d worker(s) (%d cases without a plan)",
        len(tasks),
        trials,
        workers,
        len(cases.evaluations) - len(tasks),
    )
    table = evaluate_all(tasks, cfg, trials=trials, base_seed=seed, workers=workers)
    out = Path(get(cfg, "paths.evaluation", str))
    write_table(table, out / "trials.csv")
    summary = {
        "cases": len(cases.evaluations),
        "executed_cases": len(tasks),
        "trials": int((table["trial"] >= 0).sum()),
        "successes": int(table["success"].sum()),
        "outcomes": table["outcome"].value_counts().to_dict(),
        "workers": workers,
        "wall_time_s": round(time.perf_counter() - start, 3),
    }
    atomic_write_json(out / "summary.json", summary)
    logger.info("%(trials)d trials, %(successes)d held", summary)


if __name__ == "__main__":
    main()
