"""DVC stage `plan` / `plan_grid`: compute every trajectory of Table 1 or of the suction grid.

    python stages/plan.py --kind table   # Table 1: all methods x masses x problems
    python stages/plan.py --kind grid    # suction grid: GOMP-ST over d_safe x mass

Reads params.yaml (experiment, planner, robot, gripper, object, paths); writes
``{paths.plans}/{kind}/*.npz`` (one trajectory per feasible plan), ``{paths.plans}/{kind}.csv``
(one row per plan: status, motion and compute time, QP solves, reason) and
``{paths.plans}/{kind}_summary.json`` (counts and the stage's wall time).
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import logging
import time
from pathlib import Path

from gompst.config import HEADLINE, get, get_int, load_params
from gompst.experiments.batch import write_table
from gompst.experiments.cases import build_cases
from gompst.experiments.planning import plan_all
from gompst.io import atomic_directory, atomic_write_json

logger = logging.getLogger("stages.plan")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kind", choices=("table", "grid"), required=True)
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument(
        "--regime", default=HEADLINE, help="regime of experiment.regimes (default: headline)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    start = time.perf_counter()
    cfg = load_params(args.params, regime=args.regime)
    cases = build_cases(cfg)
    todo = cases.table_plans if args.kind == "table" else cases.grid_plans
    plans_dir = Path(get(cfg, "paths.plans", str))
    out_dir = plans_dir / args.kind
    workers = get_int(cfg, "experiment.workers", minimum=1)
    logger.info("planning %d %s cases on %d worker(s)", len(todo), args.kind, workers)
    with atomic_directory(out_dir) as tmp:
        table = plan_all(
            todo,
            cfg,
            write_dir=tmp,
            final_dir=out_dir,
            geometry_mass_kg=max(cases.masses_kg),
            workers=workers,
        )
    write_table(table, plans_dir / f"{args.kind}.csv")
    feasible = int(table["feasible"].sum())
    summary = {
        "kind": args.kind,
        "plans": len(table),
        "feasible": feasible,
        "statuses": table["status"].value_counts().to_dict(),
        "workers": workers,
        "wall_time_s": round(time.perf_counter() - start, 3),
    }
    atomic_write_json(plans_dir / f"{args.kind}_summary.json", summary)
    logger.info("%d of %d plans feasible in %.1f s", feasible, len(table), summary["wall_time_s"])


if __name__ == "__main__":
    main()
