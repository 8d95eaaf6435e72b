"""Benchmark: the learned warm start on the requests it was never trained on, and on training ones.

Draws the ``warmstart_data`` stage's requests again (same settings and seed, so the same
problems), and plans in one process, cold-started as configured and then with the warm start
(``data/<regime>/warmstart/model.pt`` or ``--model``): the held-back requests, and
``--train-sample`` of the training requests (the first ones, paper problems included). A first
pass over the problems compiles every QP structure, so both columns are warm-process figures.
Per set: compute time per plan (median, p90, max), QP solves per plan, plans over 1 s, and how
many warm-started motions were shorter, equal or longer than the cold ones (longer or a lost plan
would be a defect: listed). Last stdout line: the JSON summary.

    .venv/bin/python benchmarks/warm_start.py [--regime paper] [--train-sample 40] [--record FILE]

``--record`` also writes the summary with the command, machine and load (``benchmarks/record.py``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import record

from gompst.config import REPO_ROOT, get, load_params, settings
from gompst.experiments.cases import Variant, model_path
from gompst.experiments.warmstart_data import WarmStartDataSettings, draw_requests
from gompst.planner import PlannerSettings, PlanRequest, plan
from gompst.planner.qp import QPCache
from gompst.planner.warmstart import LearnedWarmStart
from gompst.problem import load_problem_set, problem_from_dict
from gompst.robot.model import load_robot_from_params


def _row(res, wall: float) -> dict:
    return {
        "feasible": res.feasible,
        "compute_s": wall,
        "qp_solves": res.qp_solves,
        "motion_s": res.motion_time_s,
        "used": bool(res.warm_start is not None and res.warm_start.used),
    }


def _summary(rows: list[dict], goal_s: float) -> dict:
    if not rows:
        return {"plans": 0}
    t = np.array([r["compute_s"] for r in rows])
    return {
        "plans": len(rows),
        "median_plan_s": float(np.median(t)),
        "p90_plan_s": float(np.percentile(t, 90)),
        "max_plan_s": float(t.max()),
        "over_goal": int(np.sum(t > goal_s)),
        "qp_solves_per_plan_median": float(np.median([r["qp_solves"] for r in rows])),
        "feasible": sum(r["feasible"] for r in rows),
    }


def summarise(results: dict[str, dict[str, list[dict]]], goal_s: float) -> dict:
    """Per set of ``results`` (``held_back``, ``training``: the ``cold`` and ``warm`` rows of
    :func:`_row`, request by request): both columns' figures and how many warm-started motions
    were shorter, equal or longer; prints the table."""
    summary: dict = {"sets": {}}
    print(
        f"{'set':10s} {'plans':>5s} {'median s':>16s} {'p90 s':>16s} {'max s':>16s} "
        f"{'QPs/plan':>12s} {'over goal':>10s} {'shorter/equal/longer':>22s} {'used':>6s}"
    )
    for name, cols in results.items():
        a, b = _summary(cols["cold"], goal_s), _summary(cols["warm"], goal_s)
        pairs = [
            (c["motion_s"], w["motion_s"])
            for c, w in zip(cols["cold"], cols["warm"], strict=True)
            if c["feasible"] and w["feasible"]
        ]
        shorter = sum(w < c - 1e-9 for c, w in pairs)
        longer = sum(w > c + 1e-9 for c, w in pairs)
        used = sum(r["used"] for r in cols["warm"])
        summary["sets"][name] = {
            "cold": a,
            "warm": b,
            "motion_shorter": shorter,
            "motion_equal": len(pairs) - shorter - longer,
            "motion_longer": longer,
            "warm_used": used,
        }
        if not a["plans"]:
            continue
        print(
            f"{name:10s} {a['plans']:5d} {a['median_plan_s']:6.3f} -> {b['median_plan_s']:6.3f} "
            f"{a['p90_plan_s']:6.3f} -> {b['p90_plan_s']:6.3f} "
            f"{a['max_plan_s']:6.3f} -> {b['max_plan_s']:6.3f} "
            f"{a['qp_solves_per_plan_median']:4.0f} -> {b['qp_solves_per_plan_median']:4.0f} "
            f"{a['over_goal']:4d} -> {b['over_goal']:<3d} "
            f"{shorter:>10d}/{len(pairs) - shorter - longer}/{longer:<5d} {used:4d}"
        )
    return summary


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--regime", default="headline")
    ap.add_argument("--model", default=None, help="warm-start file (default: the stage's)")
    ap.add_argument("--train-sample", type=int, default=40, help="training requests also run")
    ap.add_argument("--goal", type=float, default=1.0, help="compute-time goal per plan (s)")
    record.add_record_argument(ap, "warm_start_<regime>")
    return ap


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    run = record.start()
    params = load_params(REPO_ROOT / "params.yaml", regime=args.regime)
    path = args.model or REPO_ROOT / get(params, "paths.warmstart", str) / "model.pt"
    warm_start = LearnedWarmStart.load(path)
    robot = load_robot_from_params(params)
    planner = settings(params, "planner", PlannerSettings)
    data = settings(params, "warmstart.data", WarmStartDataSettings)
    requests = draw_requests(params, robot, data, load_problem_set(params, robot=robot))
    held = [r for r in requests if r.split == "held_back"]
    train = [r for r in requests if r.split == "train"]
    sample = (
        train[: max(0, args.train_sample - data.paper_requests)]
        + [r for r in train if r.origin != "random"][: min(args.train_sample, data.paper_requests)]
    )
    cache = QPCache(max_entries=64)

    def request(r) -> PlanRequest:
        return PlanRequest(
            problem_from_dict(r.problem),
            "gompst",
            mass_kg=r.mass_kg,
            model_path=model_path(params, Variant("gompst", r.h, round(r.d_safe, 6))),
            d_safe=r.d_safe,
        )

    t_compile = time.perf_counter()
    for r in held + sample:  # compile every QP structure first: warm-process figures below
        plan(request(r), robot, planner, cache=cache)
    print(f"compile pass: {time.perf_counter() - t_compile:.1f} s", file=sys.stderr)
    results: dict[str, dict[str, list[dict]]] = {}
    changed: list[str] = []
    for name, subset in (("held_back", held), ("training", sample)):
        cols: dict[str, list[dict]] = {"cold": [], "warm": []}
        for r in subset:
            for key, ws in (("cold", None), ("warm", warm_start)):
                t0 = time.perf_counter()
                res = plan(request(r), robot, planner, cache=cache, warm_start=ws)
                cols[key].append(_row(res, time.perf_counter() - t0))
            c, w = cols["cold"][-1], cols["warm"][-1]
            if c["feasible"] != w["feasible"] or (
                w["feasible"] and w["motion_s"] > c["motion_s"] + 1e-9
            ):
                changed.append(
                    f"{name} request {r.index}: cold {c['motion_s']}, warm {w['motion_s']}"
                )
        results[name] = cols
    print(f"learned warm start {path}; compute per plan, warm process")
    summary = {"model": str(path), **summarise(results, args.goal), "lengthened_or_lost": changed}
    for line in changed:
        print(f"warm start lengthened or lost a plan: {line}")
    print(json.dumps(record.write_record(args.record, summary, run), sort_keys=True))


if __name__ == "__main__":
    main()
