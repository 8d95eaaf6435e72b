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

``--compare-waypoint-collision`` runs the whole workload twice in the same process, first with
the collision margin kept at the waypoints only (``planner.collision_check_period_s=null``, the
behaviour before issue 23), then as configured (the interpolated setpoint stream), and prints per
method the compute time, the motion time and the smallest clearance on the 1 ms stream side by
side (the summary's ``presets`` are those of the configured run; ``waypoint_collision`` holds the
comparison).

``--warm-start [FILE]`` (default ``data/<regime>/warmstart/model.pt``, the ``warmstart`` stage's
network) runs the workload twice in the same process, cold-started as configured and then with
the learned warm start, and prints per method and GOMP-ST column both runs side by side: compute
time per plan (median, p90, max), QP solves per plan, plans over the goal, and the motion times
(the warm start may not lengthen any plan: the cases where it did are listed). The summary gains
``warm_start`` with both columns.

    .venv/bin/python benchmarks/planner_table.py [--repeats 2] [--goal 1.0] [--regime paper]
        [--compare-waypoint-collision] [--warm-start [FILE]] [--record FILE]

``--record`` also writes the summary with the command, machine and load (``benchmarks/record.py``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import numpy as np
import record

from gompst.config import REPO_ROOT, load_params, settings
from gompst.experiments.cases import build_cases, model_path, problem_path
from gompst.planner import PlannerSettings, PlanRequest, plan
from gompst.planner.feasibility import measure_clearance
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


def _workload(
    cases, masses, problems, robot, planner, params, args, warm_start=None, passes=None
) -> list[dict]:
    """One cold and ``args.repeats`` warm passes of every case with ``planner`` (and the learned
    ``warm_start``, if given); a row per warm plan (compute time, QPs, motion time, peak jerk /
    limit, clearance on the 1 ms stream). Each pass's wall time is appended to ``passes``."""
    cache = QPCache(max_entries=64)
    models = {}
    rows: list[dict] = []
    label = (
        "waypoints only"
        if planner.collision_check_period_s is None
        else f"stream every {planner.collision_check_period_s * 1e3:g} ms"
    ) + (", learned warm start" if warm_start is not None else "")
    for rep in range(args.repeats + 1):
        t_pass = time.perf_counter()
        for case in cases:
            mass = case.mass_kg if case.mass_kg is not None else max(masses)
            req = PlanRequest(
                problems[case.problem],
                case.variant.method,
                # as the plan stage: a mass-independent preset plans with the heaviest block
                mass_kg=mass,
                model_path=model_path(params, case.variant),
                d_safe=case.variant.d_safe,
            )
            t0 = time.perf_counter()
            res = plan(req, robot, planner, cache=cache, warm_start=warm_start)
            wall = time.perf_counter() - t0
            if rep > 0:
                row = {
                    "method": case.variant.method,
                    "column": case.variant.label,
                    "case": case.plan_id,
                    "feasible": res.feasible,
                    "compute_s": wall,
                    "qp_solves": res.qp_solves,
                    "motion_s": res.motion_time_s,
                    "warm_used": bool(res.warm_start is not None and res.warm_start.used),
                    "clearance_1ms_m": None,
                    "peak_jerk": float("nan")
                    if res.trajectory is None
                    else peak_jerk_ratio(
                        res.trajectory.qdd, res.trajectory.t_step_s, robot.qddd_max
                    ),
                    "raw_peak_jerk": None
                    if res.trajectory is None
                    else res.trajectory.metadata.get("raw_peak_jerk_ratio"),
                }
                if res.feasible and rep == 1:
                    key = (case.problem, mass)
                    if key not in models:
                        models[key] = _AllPairs(problems[case.problem].collision_model(robot, mass))
                    tr = res.trajectory
                    c = measure_clearance(models[key], tr.q, tr.qd, tr.qdd, tr.t_step_s, 1e-3)
                    row["clearance_1ms_m"] = None if c is None else c.distance_m
                rows.append(row)
        wall_pass = time.perf_counter() - t_pass
        if passes is not None:
            passes.append({"run": label, "pass": rep, "plans": len(cases), "wall_s": wall_pass})
        print(
            f"[{label}] pass {rep} ({'cold' if rep == 0 else 'warm'}): {len(cases)} plans in "
            f"{wall_pass:.1f} s",
            file=sys.stderr,
        )
    return rows


class _AllPairs:
    """Every pair of a collision model, for :func:`measure_clearance`."""

    def __init__(self, model) -> None:
        self.model = model
        self.pair_names = model.pair_names

    def all_distances(self, q):
        return self.model.distances_batch(q)


def _compare(runs: dict[str, list[dict]]) -> dict:
    """Per method: median compute time, median motion time, smallest 1 ms clearance and
    feasible plans, waypoints-only vs configured (printed, and returned for the summary)."""
    out: dict = {}
    methods = list(dict.fromkeys(r["method"] for r in runs["configured"]))
    print("\nCollision margin at the waypoints only -> on the setpoint stream (warm passes)")
    print(
        f"{'method':10s} {'median compute s':>20s} {'median motion s':>18s} "
        f"{'total motion s':>18s} {'min 1 ms clearance mm':>24s} {'feasible':>10s}"
    )
    for m in methods:
        cols = {}
        for key, rows in runs.items():
            mine = [r for r in rows if r["method"] == m]
            motion = [r["motion_s"] for r in mine if r["motion_s"] is not None]
            first = {r["case"]: r for r in mine}  # motion time is the same in every pass
            clear = [r["clearance_1ms_m"] for r in mine if r["clearance_1ms_m"] is not None]
            cols[key] = {
                "median_plan_s": float(np.median([r["compute_s"] for r in mine])),
                "median_motion_s": float(np.median(motion)) if motion else None,
                "total_motion_s": float(
                    sum(r["motion_s"] for r in first.values() if r["motion_s"] is not None)
                ),
                "min_clearance_1ms_m": float(min(clear)) if clear else None,
                "feasible": sum(r["feasible"] for r in first.values()),
                "plans": len(first),
            }
        a, b = cols["waypoints"], cols["configured"]

        def pair(x, y, scale=1.0, fmt=".3f"):
            def f(v):
                return "-" if v is None else format(v * scale, fmt)

            return f"{f(x)} -> {f(y)}"

        print(
            f"{m:10s} {pair(a['median_plan_s'], b['median_plan_s']):>20s} "
            f"{pair(a['median_motion_s'], b['median_motion_s']):>18s} "
            f"{pair(a['total_motion_s'], b['total_motion_s'], fmt='.2f'):>18s} "
            f"{pair(a['min_clearance_1ms_m'], b['min_clearance_1ms_m'], 1e3, '.2f'):>24s} "
            f"{a['feasible']:>4d} -> {b['feasible']:<3d}/{b['plans']}"
        )
        out[m] = cols
    return out


def _compare_warm(runs: dict[str, list[dict]], goal_s: float) -> dict:
    """Cold vs learned warm start per method and GOMP-ST column (printed and returned)."""
    out: dict = {}
    names = list(dict.fromkeys(r["method"] for r in runs["configured"]))
    names += list(dict.fromkeys(r["column"] for r in runs["configured"] if r["method"] == "gompst"))
    print("\nCold start -> learned warm start (warm passes; per plan)")
    print(
        f"{'method / column':24s} {'median s':>16s} {'p90 s':>16s} {'max s':>16s} "
        f"{'QPs/plan':>12s} {'over goal':>10s} {'motion sum s':>16s} {'warm used':>9s}"
    )
    longer: list[str] = []
    for name in names:
        cols = {}
        for key in ("configured", "warm"):
            mine = [r for r in runs[key] if name in (r["method"], r["column"])]
            cols[key] = {
                **_stats(mine, goal_s),
                "total_motion_s": float(
                    sum({r["case"]: r["motion_s"] or 0.0 for r in mine}.values())
                ),
                "warm_used": sum(r["warm_used"] for r in mine),
            }
        a, b = cols["configured"], cols["warm"]
        print(
            f"{name:24s} {a['median_plan_s']:6.3f} -> {b['median_plan_s']:6.3f} "
            f"{a['p90_plan_s']:6.3f} -> {b['p90_plan_s']:6.3f} "
            f"{a['max_plan_s']:6.3f} -> {b['max_plan_s']:6.3f} "
            f"{a['qp_solves_per_plan_median']:4.0f} -> {b['qp_solves_per_plan_median']:4.0f} "
            f"{a['over_goal']:4d} -> {b['over_goal']:<3d} "
            f"{a['total_motion_s']:6.2f} -> {b['total_motion_s']:6.2f} "
            f"{b['warm_used']:4d}/{b['plans']}"
        )
        out[name] = cols
    cold = {r["case"]: r for r in runs["configured"]}
    for r in runs["warm"]:
        c = cold[r["case"]]
        if r["feasible"] != c["feasible"] or (
            r["feasible"] and r["motion_s"] > c["motion_s"] + 1e-9
        ):
            longer.append(r["case"])
    for case in sorted(set(longer)):
        print(f"warm start lengthened or lost the plan: {case}")
    out["lengthened_or_lost"] = sorted(set(longer))
    return out


def summarise(runs: dict[str, list[dict]], repeats: int, goal_s: float) -> dict:
    """The JSON summary of the workload's ``runs`` (rows of :func:`_workload` under
    ``configured``, and ``waypoints`` / ``warm`` when those were run), printing its tables:
    ``presets`` per method and GOMP-ST column, ``over_goal_cases``, ``waypoint_collision``,
    ``warm_start``."""
    rows = runs["configured"]
    summary: dict = {"repeats": repeats, "goal_s": goal_s, "presets": {}}
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r["method"], []).append(r)
    for r in rows:
        if r["method"] == "gompst":
            groups.setdefault(r["column"], []).append(r)
    print(f"Table 1 plans, {repeats} warm passes; goal {goal_s:g} s per plan")
    print(
        f"{'method / column':24s} plans  median    p90    max  over goal  QPs/plan  motion  "
        "peak jerk / limit (TOPP-RA unsmoothed)"
    )
    for name, group in groups.items():
        s = _stats(group, goal_s)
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
    slow = {case: float(np.median(t)) for case, t in per_case.items() if max(t) > goal_s}
    summary["over_goal_cases"] = slow
    for case in sorted(slow, key=lambda c: -slow[c]):
        times = ", ".join(f"{t:.3f}" for t in per_case[case])
        print(f"over {goal_s:g} s in some pass: {case}  ({times} s)")
    if "waypoints" in runs:
        summary["waypoint_collision"] = _compare(runs)
    if "warm" in runs:
        summary["warm_start"] = _compare_warm(runs, goal_s)
    return summary


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2, help="warm passes after the cold one")
    ap.add_argument("--goal", type=float, default=1.0, help="compute-time goal per plan (s)")
    ap.add_argument("--regime", default="headline", help="cell regime whose models to use")
    ap.add_argument(
        "--compare-waypoint-collision",
        action="store_true",
        help="also run the workload with the collision margin at the waypoints only, first",
    )
    ap.add_argument(
        "--warm-start",
        nargs="?",
        const="default",
        default=None,
        help="also run it with the learned warm start (FILE; default data/<regime>/warmstart/"
        "model.pt)",
    )
    record.add_record_argument(ap, "planner_table")
    return ap


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    run = record.start()
    params = load_params(REPO_ROOT / "params.yaml", regime=args.regime)
    experiment = build_cases(params)
    cases, masses = experiment.table_plans, experiment.masses_kg
    missing = sorted(
        {str(p) for c in cases if (p := model_path(params, c.variant)) and not p.is_file()}
    )
    if missing:
        sys.exit(f"model files not found: {missing} (run `dvc repro` first)")
    robot = load_robot_from_params(params)
    configured = settings(params, "planner", PlannerSettings)
    problems = {c.problem: load_problem(problem_path(params, c.problem)) for c in cases}
    runs: dict[str, list[dict]] = {}
    passes: list[dict] = []
    common = (cases, masses, problems, robot)
    if args.compare_waypoint_collision:
        waypoints_only = dataclasses.replace(configured, collision_check_period_s=None)
        runs["waypoints"] = _workload(*common, waypoints_only, params, args, passes=passes)
    runs["configured"] = _workload(*common, configured, params, args, passes=passes)
    if args.warm_start is not None:
        from gompst.config import get
        from gompst.planner.warmstart import LearnedWarmStart

        path = args.warm_start
        if path == "default":
            path = REPO_ROOT / get(params, "paths.warmstart", str) / "model.pt"
        warm = LearnedWarmStart.load(path)
        runs["warm"] = _workload(*common, configured, params, args, warm, passes=passes)
    summary = summarise(runs, args.repeats, args.goal)
    summary["regime"] = args.regime
    summary["passes"] = passes
    print(json.dumps(record.write_record(args.record, summary, run), sort_keys=True))


if __name__ == "__main__":
    main()
