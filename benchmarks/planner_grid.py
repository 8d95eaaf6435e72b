"""Benchmark: the suction-grid plans (GOMP-ST, h = 6, on the 0.9 m problem) in one process.

The workload of the ``plan_grid`` stage without its worker pool: every (d_safe, mass) of
``--d-safe`` × ``experiment.grid.masses_kg`` planned once, warm-started QP cache shared. Prints the
total QP solves and wall time, the number of feasible plans and the motion times (s) as CSV, so
two versions of the planner can be compared case by case (same motion times, fewer QPs …).

    .venv/bin/python benchmarks/planner_grid.py [--d-safe 0.05 0.25 0.55 0.75] [--csv OUT]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from gompst.config import REPO_ROOT, load_params, settings
from gompst.planner import PlannerSettings, PlanRequest, plan
from gompst.planner.qp import QPCache
from gompst.problem import load_problem
from gompst.robot.model import load_robot_from_params


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--d-safe", type=float, nargs="+", default=[0.05, 0.25, 0.55, 0.75])
    ap.add_argument("--model", type=Path, default=None, help="default: the regime's h6 model")
    ap.add_argument("--regime", default="headline", help="cell regime whose models to use")
    ap.add_argument("--csv", type=Path, default=None, help="also write the per-case rows here")
    args = ap.parse_args()
    params = load_params(REPO_ROOT / "params.yaml", regime=args.regime)
    if args.model is None:
        args.model = REPO_ROOT / params.paths.models / "h6/model.pt"
    if not args.model.is_file():
        sys.exit(f"model file {args.model}: not found (run `dvc repro` first)")
    robot = load_robot_from_params(params)
    planner = settings(params, "planner", PlannerSettings)
    problem = load_problem(REPO_ROOT / "conf/problem/files/transport_0.9m.yaml")
    masses = [float(m) for m in params.experiment.grid.masses_kg]
    cache = QPCache()
    rows = ["d_safe,mass_kg,feasible,motion_time_s,qp_solves,compute_s"]
    solves, feasible, t0 = 0, 0, time.perf_counter()
    for d_safe in args.d_safe:
        for mass in masses:
            req = PlanRequest(problem, "gompst", mass_kg=mass, model_path=args.model, d_safe=d_safe)
            res = plan(req, robot, planner, cache=cache)
            solves += res.qp_solves
            feasible += res.feasible
            motion = f"{res.motion_time_s:.3f}" if res.feasible else ""
            rows.append(
                f"{d_safe:g},{mass:g},{res.feasible},{motion},{res.qp_solves},"
                f"{res.compute_time_s:.3f}"
            )
    wall = time.perf_counter() - t0
    text = "\n".join(rows) + "\n"
    if args.csv is not None:
        args.csv.write_text(text, encoding="utf-8")
    print(text, end="")
    print(
        f"{len(rows) - 1} grid plans: {feasible} feasible, {solves} QP solves, {wall:.1f} s "
        f"wall (one process)"
    )


if __name__ == "__main__":
    main()
