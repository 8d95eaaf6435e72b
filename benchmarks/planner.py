"""Benchmark: complete time-optimal plans per preset on the paper's three problems.

For every preset (J-GOMP, GOMP-FIT unimodal / multimodal, GOMP-ST) and problem, one *cold* plan
(first use of the preset: imports, compiling the QP structures no earlier row compiled) and then
``--repeats`` warm plans (compiled QPs reused from the cache, as in the plan stage or a
long-running planning service). Prints, per
preset, median and 90th-percentile compute time per plan (warm), the cold time, QP solves per
plan, time per QP solve, and where the time goes (QP solve, linearisation = constraint values and
Jacobians incl. the network, compilation, other). GOMP-ST runs once per ``--d-safe`` value: by
default the headline 0.5 (with the trained network it barely binds on these problems) and 0.05,
where the learned constraint binds and sets the motion time. Last stdout line: the JSON summary.

Model files: GOMP-ST uses ``--model`` if given, else the trained
``data/<regime>/models/h6/model.pt`` when
it exists, else a synthetic shear network with the trained model's shape of input (h = 6; fails
above 5 m/s² mean lateral specific force). The summary's ``gompst_model`` says which. GOMP-FIT uses
``data/<regime>/models/analytic/analytic.json`` if present, else the datasheet model.

    .venv/bin/python benchmarks/planner.py [--repeats 3] [--mass 1.5] [--d-safe 0.5 0.05]
        [--presets gompst] [--scaled-estimate] [--record FILE]

``--record`` also writes the summary with the command, machine and load (``benchmarks/record.py``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import record

from gompst.config import REPO_ROOT, load_params, settings
from gompst.planner import PlannerSettings, PlanRequest, plan
from gompst.planner.presets import PRESETS
from gompst.planner.qp import QPCache
from gompst.problem import load_problem
from gompst.robot.model import load_robot_from_params

PROBLEMS = ("transport_0.8m", "transport_0.9m", "transport_1.0m")


def synthetic_shear_model(path: Path, h: int = 6, threshold: float = 5.0) -> Path:
    """Write an ELU network g = σ(2 (mean_j(|s_x| + |s_y|) − threshold)) as a model file."""
    import torch

    from gompst.learn.mlp import SuctionMLP, input_size
    from gompst.learn.modelfile import ModelCard, save_model

    net = SuctionMLP(h, (4 * h,))
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        for j in range(h):
            for k in range(2):
                for si, sign in enumerate((1.0, -1.0)):
                    unit = 4 * j + 2 * k + si
                    net.net[0].weight[unit, 3 * j + k] = sign
                    net.net[2].weight[0, unit] = 2.0 / h
        net.net[2].bias.fill_(-2.0 * threshold)
    n = input_size(h)
    card = ModelCard(
        h=h,
        t_step_s=0.024,
        hidden_sizes=(4 * h,),
        normalisation={"mean": [0.0] * n, "std": [1.0] * n},
        training_data_hash="synthetic-shear-benchmark",
    )
    save_model(path, net, card)
    return path


def summarise(rows: list[dict], cold_first_s: float) -> dict:
    """One preset's figures from its warm plans' ``rows`` (``problem``, ``feasible``,
    ``motion_time_s``, ``compute_s``, ``qp_solves`` and the plan's ``qp_s``, ``linearise_s``,
    ``compile_s``) and its first (cold) plan's time."""
    times = np.array([r["compute_s"] for r in rows])
    solves = np.array([r["qp_solves"] for r in rows])
    qp_s = sum(r.get("qp_s", 0.0) for r in rows)  # the uod-toppra presets solve no QP
    lin_s = sum(r.get("linearise_s", 0.0) for r in rows)
    comp_s = sum(r.get("compile_s", 0.0) for r in rows)
    total = float(times.sum())
    motion = {r["problem"]: r["motion_time_s"] for r in rows[: len(PROBLEMS)]}
    return {
        "plans": len(rows),
        "median_plan_s": float(np.median(times)),
        "p90_plan_s": float(np.percentile(times, 90)),
        "cold_first_plan_s": cold_first_s,
        "qp_solves_per_plan_median": float(np.median(solves)),
        "time_per_qp_solve_ms": 1e3 * qp_s / int(solves.sum()) if solves.sum() else None,
        "share_qp": qp_s / total,
        "share_linearise": lin_s / total,
        "share_compile": comp_s / total,
        "share_other": max(0.0, 1 - (qp_s + lin_s + comp_s) / total),
        "motion_time_s": motion,
        "motion_time_mean_s": statistics.mean(v for v in motion.values() if v)
        if any(motion.values())
        else None,
        "all_feasible": all(r["feasible"] for r in rows),
    }


def runs(presets: list[str], d_safes: list[float]) -> list[tuple[str, str, float | None]]:
    """(label, preset, d_safe) of each configuration timed: GOMP-ST once per ``d_safes``."""
    return [
        (f"gompst d_safe={d:g}" if preset == "gompst" else preset, preset, d)
        for preset in presets
        for d in (d_safes if preset == "gompst" else [None])
    ]


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--regime", default="headline", help="cell regime whose models to use")
    ap.add_argument("--mass", type=float, default=1.5)
    ap.add_argument("--d-safe", type=float, nargs="+", default=[0.5, 0.05])
    ap.add_argument("--model", type=Path, default=None, help="GOMP-ST model file")
    ap.add_argument("--presets", nargs="*", default=list(PRESETS))
    ap.add_argument(
        "--scaled-estimate",
        action="store_true",
        help="start constrained searches at the time-scaled J-GOMP estimate (docs/planner.md)",
    )
    record.add_record_argument(ap, "planner")
    return ap


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    run = record.start()

    params = load_params(REPO_ROOT / "params.yaml", regime=args.regime)
    planner = settings(params, "planner", PlannerSettings)
    if args.scaled_estimate:
        planner = dataclasses.replace(planner, scaled_estimate=True)
    robot = load_robot_from_params(params)
    problems = {n: load_problem(REPO_ROOT / "conf/problem/files" / f"{n}.yaml") for n in PROBLEMS}
    tmp = Path(tempfile.mkdtemp(prefix="gompst-bench-"))
    trained = REPO_ROOT / params.paths.models / "h6/model.pt"
    if args.model is not None:
        gompst_model, model_label = args.model, str(args.model)
    elif trained.is_file():
        gompst_model, model_label = trained, str(trained.relative_to(REPO_ROOT))
    else:
        gompst_model = synthetic_shear_model(tmp / "h6" / "model.pt")
        model_label = "synthetic shear network (h=6)"
    analytic = REPO_ROOT / params.paths.analytic / "analytic.json"
    analytic = analytic if analytic.is_file() else None
    models = {
        "gompst": gompst_model,
        "gompfit-unimodal": analytic,
        "gompfit-multimodal": analytic,
        "uod-toppra-multimodal": analytic,
    }

    cache = QPCache(max_entries=64)
    summary: dict = {
        "regime": args.regime,
        "repeats": args.repeats,
        "mass_kg": args.mass,
        "d_safe": args.d_safe,
        "scaled_estimate": planner.scaled_estimate,
        "gompst_model": model_label,
        "analytic_model": str(analytic.relative_to(REPO_ROOT)) if analytic else "datasheet",
        "presets": {},
    }
    for label, preset, d_safe in runs(args.presets, args.d_safe):
        rows = []
        cold_first = None
        for rep in range(args.repeats + 1):
            for name, problem in problems.items():
                req = PlanRequest(
                    problem,
                    preset,
                    mass_kg=args.mass,
                    model_path=models.get(preset),
                    d_safe=d_safe,
                )
                t0 = time.perf_counter()
                res = plan(req, robot, planner, cache=cache)
                wall = time.perf_counter() - t0
                row = {
                    "problem": name,
                    "feasible": res.feasible,
                    "motion_time_s": res.motion_time_s,
                    "compute_s": wall,
                    "qp_solves": res.qp_solves,
                    **{k: v for k, v in res.timings.items() if k != "ruckig_time_s"},
                }
                if rep == 0:
                    cold_first = wall if cold_first is None else cold_first
                else:
                    rows.append(row)
                print(
                    f"{label:20s} {name} rep {rep}: feasible={res.feasible} "
                    f"T={res.motion_time_s} compute={wall:.3f}s QPs={res.qp_solves} "
                    f"tried={res.tried_horizons}",
                    file=sys.stderr,
                )
        summary["presets"][label] = summarise(rows, cold_first)
    summary["compiled_structures"] = len(cache)
    for preset, s in summary["presets"].items():
        print(
            f"{preset:21s} median {s['median_plan_s']:.3f} s  p90 {s['p90_plan_s']:.3f} s  "
            f"cold {s['cold_first_plan_s']:.2f} s  QPs/plan {s['qp_solves_per_plan_median']:.0f}  "
            f"{s['time_per_qp_solve_ms'] or 0.0:.1f} ms/QP  qp {100 * s['share_qp']:.0f}% "
            f"lin {100 * s['share_linearise']:.0f}% other {100 * s['share_other']:.0f}%  "
            f"T {s['motion_time_mean_s'] or float('nan'):.3f} s"
        )
    print(json.dumps(record.write_record(args.record, summary, run), sort_keys=True))


if __name__ == "__main__":
    main()
