"""Benchmark: the suction-grid plans (GOMP-ST, h = 6, on the 0.9 m problem) in one process.

The workload of the ``plan_grid`` stage without its worker pool: every (d_safe, mass) of
``--d-safe`` × ``experiment.grid.masses_kg`` planned once, warm-started QP cache shared. Prints the
total QP solves and wall time, the number of feasible plans and the motion times (s) as CSV, so
two versions of the planner can be compared case by case (same motion times, fewer QPs …).

    .venv/bin/python benchmarks/planner_grid.py [--d-safe 0.05 0.25 0.55 0.75] [--csv OUT]
        [--record FILE]

``--record`` writes the totals and the per-case rows as JSON with the command, machine and load
(``benchmarks/record.py``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import record

from gompst.config import REPO_ROOT, load_params, settings
from gompst.planner import PlannerSettings, PlanRequest, plan
from gompst.planner.qp import QPCache
from gompst.problem import load_problem
from gompst.robot.model import load_robot_from_params


def summarise(cases: list[dict], wall_s: float) -> dict:
    """Totals of the grid's ``cases`` (``d_safe``, ``mass_kg``, ``feasible``, ``motion_time_s``,
    ``qp_solves``, ``compute_s``) planned in ``wall_s``, and the cases themselves."""
    solves = sum(c["qp_solves"] for c in cases)
    return {
        "cases": len(cases),
        "feasible": sum(bool(c["feasible"]) for c in cases),
        "qp_solves": solves,
        "wall_s": wall_s,
        "ms_per_qp_solve": 1e3 * wall_s / max(solves, 1),
        "rows": cases,
    }


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--d-safe", type=float, nargs="+", default=[0.05, 0.25, 0.55, 0.75])
    ap.add_argument("--model", type=Path, default=None, help="default: the regime's h6 model")
    ap.add_argument("--regime", default="headline", help="cell regime whose models to use")
    ap.add_argument("--csv", type=Path, default=None, help="also write the per-case rows here")
    record.add_record_argument(ap, "planner_grid")
    return ap


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    run = record.start()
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
    cases: list[dict] = []
    t0 = time.perf_counter()
    for d_safe in args.d_safe:
        for mass in masses:
            req = PlanRequest(problem, "gompst", mass_kg=mass, model_path=args.model, d_safe=d_safe)
            res = plan(req, robot, planner, cache=cache)
            cases.append(
                {
                    "d_safe": d_safe,
                    "mass_kg": mass,
                    "feasible": bool(res.feasible),
                    "motion_time_s": res.motion_time_s if res.feasible else None,
                    "qp_solves": res.qp_solves,
                    "compute_s": res.compute_time_s,
                }
            )
    summary = summarise(cases, time.perf_counter() - t0)
    summary["regime"] = args.regime
    rows = ["d_safe,mass_kg,feasible,motion_time_s,qp_solves,compute_s"]
    for c in cases:
        motion = "" if c["motion_time_s"] is None else f"{c['motion_time_s']:.3f}"
        rows.append(
            f"{c['d_safe']:g},{c['mass_kg']:g},{c['feasible']},{motion},{c['qp_solves']},"
            f"{c['compute_s']:.3f}"
        )
    text = "\n".join(rows) + "\n"
    if args.csv is not None:
        args.csv.write_text(text, encoding="utf-8")
    print(text, end="")
    print(
        f"{summary['cases']} grid plans: {summary['feasible']} feasible, {summary['qp_solves']} "
        f"QP solves, {summary['wall_s']:.1f} s wall (one process)"
    )
    record.write_record(args.record, summary, run)


if __name__ == "__main__":
    main()
