"""Benchmark: every plan of the paper's Table 1, per method and per column, in one process.

The workload of the ``plan`` stage's Table 1 cases without its worker pool
(``gompst.experiments.cases.build_cases``: the baselines and the GOMP-ST columns
``experiment.gompst_variants`` + the headline, × ``experiment.problems`` × ``experiment.masses_kg``,
J-GOMP once per problem), with the models the stage plans with
(``data/<regime>/models/h{h}/model.pt``, ``data/<regime>/models/analytic/analytic.json``;
``--regime``, default the headline). One cold pass (compiling every QP structure), then
``--repeats`` warm passes with the compiled QPs reused, as in the plan stage. Prints, per method
(all its columns together) and per column, the median and 90th-percentile compute time per plan
over the warm passes, the worst plan, QP solves per plan, how many plans exceed ``--goal`` and
which cases did, and the peak jerk of the trajectories as a fraction of ``robot.jerk_limit``
(``max |q̈_{t+1} − q̈_t| / (t_step j_max)`` over joints and steps; the ``uod-toppra*`` baselines
also show TOPP-RA's own time law written at ``t_step`` before its jerk smoothing).
Last stdout line: the JSON summary (``presets`` → ``median_plan_s`` …, read by
``benchmarks/tools/ab.py``).

    .venv/bin/python benchmarks/planner_table.py [--repeats 2] [--goal 1.0]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time

import numpy as np

from gompst.config import REPO_ROOT, load_params, settings
from gompst.experiments.cases import build_cases, model_path, problem_path
from gompst.planner import PlannerSettings, PlanRequest, plan
from gompst.planner.qp import QPCache
from gompst.planner.uod_toppra import peak_jerk_ratio
from gompst.problem import load_problem
from gompst.robot.model import load_robot_from_params


def _stats(rows: list[dict], goal_s: float) -> dict:
    times = np.array([r["compute_s"] for r in rows])
    return {
        "plans": len(rows),
        "median_plan_s": float(np.median(times)),
        "p90_plan_s": float(np.percentile(times, 90)),
        "max_plan_s": float(times.max()),
        "over_goal": int(np.sum(times > goal_s)),
        "qp_solves_per_plan_median": float(np.median([r["qp_solves"] for r in rows])),
        "all_feasible": all(r["feasible"] for r in rows),
        "peak_jerk_ratio_max": max((r["peak_jerk"] for r in rows), default=float("nan")),
        "raw_peak_jerk_ratio_max": max(
            (r["raw_peak_jerk"] for r in rows if r["raw_peak_jerk"] is not None),
            default=float("nan"),
        ),
        "motion_time_median_s": float(
            np.median([r["motion_s"] for r in rows if r["feasible"]] or [np.nan])
        ),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2, help="warm passes after the cold one")
    ap.add_argument("--goal", type=float, default=1.0, help="compute-time goal per plan (s)")
    ap.add_argument("--regime", default="headline", help="cell regime whose models to use")
    args = ap.parse_args()
    params = load_params(REPO_ROOT / "params.yaml", regime=args.regime)
    experiment = build_cases(params)
    cases, masses = experiment.table_plans, experiment.masses_kg
    missing = sorted(
        {str(p) for c in cases if (p := model_path(params, c.variant)) and not p.is_file()}
    )
    if missing:
        sys.exit(f"model files not found: {missing} (run `dvc repro` first)")
    robot = load_robot_from_params(params)
    planner = settings(params, "planner", PlannerSettings)
    problems = {c.problem: load_problem(problem_path(params, c.problem)) for c in cases}
    cache = QPCache(max_entries=64)
    rows: list[dict] = []
    for rep in range(args.repeats + 1):
        t_pass = time.perf_counter()
        for case in cases:
            req = PlanRequest(
                problems[case.problem],
                case.variant.method,
                # as the plan stage: a mass-independent preset plans with the heaviest block
                mass_kg=case.mass_kg if case.mass_kg is not None else max(masses),
                model_path=model_path(params, case.variant),
                d_safe=case.variant.d_safe,
            )
            t0 = time.perf_counter()
            res = plan(req, robot, planner, cache=cache)
            wall = time.perf_counter() - t0
            traj = res.trajectory
            if rep > 0:
                rows.append(
                    {
                        "method": case.variant.method,
                        "column": case.variant.label,
                        "case": case.plan_id,
                        "feasible": res.feasible,
                        "compute_s": wall,
                        "qp_solves": res.qp_solves,
                        "motion_s": res.motion_time_s,
                        "peak_jerk": float("nan")
                        if traj is None
                        else peak_jerk_ratio(traj.qdd, traj.t_step_s, robot.qddd_max),
                        "raw_peak_jerk": None
                        if traj is None
                        else traj.metadata.get("raw_peak_jerk_ratio"),
                    }
                )
        print(
            f"pass {rep} ({'cold' if rep == 0 else 'warm'}): {len(cases)} plans in "
            f"{time.perf_counter() - t_pass:.1f} s",
            file=sys.stderr,
        )
    summary: dict = {
        "machine": f"{platform.processor() or platform.machine()}, {platform.python_version()}",
        "repeats": args.repeats,
        "goal_s": args.goal,
        "presets": {},
    }
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r["method"], []).append(r)
    for r in rows:
        if r["method"] == "gompst":
            groups.setdefault(r["column"], []).append(r)
    print(f"Table 1 plans, {args.repeats} warm passes; goal {args.goal:g} s per plan")
    print(
        f"{'method / column':24s} plans  median    p90    max  over goal  QPs/plan  motion  "
        "peak jerk / limit (TOPP-RA unsmoothed)"
    )
    for name, group in groups.items():
        s = _stats(group, args.goal)
        summary["presets"][name] = s
        print(
            f"{name:24s} {s['plans']:5d} {s['median_plan_s']:6.3f} s {s['p90_plan_s']:6.3f} "
            f"{s['max_plan_s']:6.3f} {s['over_goal']:6d}     {s['qp_solves_per_plan_median']:5.0f}"
            f"  {s['motion_time_median_s']:5.3f} s  {s['peak_jerk_ratio_max']:5.3f}"
            + (
                f" ({s['raw_peak_jerk_ratio_max']:.2f})"
                if np.isfinite(s["raw_peak_jerk_ratio_max"])
                else ""
            )
            + ("" if s["all_feasible"] else "  (not all feasible)")
        )
    per_case: dict[str, list[float]] = {}
    for r in rows:
        per_case.setdefault(r["case"], []).append(r["compute_s"])
    slow = {case: float(np.median(t)) for case, t in per_case.items() if max(t) > args.goal}
    summary["over_goal_cases"] = slow
    for case in sorted(slow, key=lambda c: -slow[c]):
        times = ", ".join(f"{t:.3f}" for t in per_case[case])
        print(f"over {args.goal:g} s in some pass: {case}  ({times} s)")
    print(json.dumps(summary, sort_keys=True))


if __name__ == "__main__":
    main()
