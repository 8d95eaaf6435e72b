"""DVC stages ``warmstart_data`` and ``warmstart``: the learned warm start of the planner.

    python stages/warmstart.py --regime paper data    # plan the seeded random requests (cold)
    python stages/warmstart.py --regime paper train   # fit the network, write model + card

``data`` (:mod:`gompst.experiments.warmstart_data`) draws ``warmstart.data`` requests and plans
them with the regime's GOMP-ST models, writing ``{paths.warmstart}/plans.npz`` and the table
``{paths.results}/warmstart/plans.csv`` with ``data_summary.json``. ``train``
(:mod:`gompst.learn.warmstart`) fits ``warmstart.net`` on the feasible training plans and writes
``{paths.warmstart}/model.pt`` + ``model.json`` (the card), the card's figures to
``{paths.results}/warmstart/metrics.json`` and ``horizon.png`` (predicted against planned
horizon, training and held-back requests).
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import logging
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from gompst.config import HEADLINE, ConfigError, get, get_int, load_params, settings
from gompst.io import atomic_path, atomic_write_json

log = logging.getLogger("stages.warmstart")


def run_data(cfg, out_dir: Path, results_dir: Path) -> None:
    from gompst.experiments.warmstart_data import (
        WarmStartDataSettings,
        draw_requests,
        plan_requests,
        write_dataset,
    )
    from gompst.problem import load_problem_set
    from gompst.robot.model import load_robot_from_params

    start = time.perf_counter()
    data = settings(cfg, "warmstart.data", WarmStartDataSettings)
    robot = load_robot_from_params(cfg)
    requests = draw_requests(cfg, robot, data, load_problem_set(cfg, robot=robot))
    workers = get_int(cfg, "experiment.workers", minimum=1)
    log.info("planning %d warm-start requests on %d worker(s)", len(requests), workers)
    rows = plan_requests(requests, cfg, workers)
    write_dataset(rows, out_dir / "plans.npz", results_dir / "plans.csv")
    feasible = [r for r in rows if r.get("feasible")]
    summary = {
        "requests": len(rows),
        "feasible": len(feasible),
        "held_back": sum(r["split"] == "held_back" for r in rows),
        "held_back_feasible": sum(r["split"] == "held_back" for r in feasible),
        "paper_requests": sum(r["origin"] != "random" for r in rows),
        "statuses": {s: sum(r["status"] == s for r in rows) for s in {r["status"] for r in rows}},
        "median_compute_time_s": float(np.median([r["compute_time_s"] for r in feasible]))
        if feasible
        else None,
        "median_qp_solves": float(np.median([r["qp_solves"] for r in feasible]))
        if feasible
        else None,
        "workers": workers,
        "wall_time_s": round(time.perf_counter() - start, 3),
    }
    atomic_write_json(results_dir / "data_summary.json", summary)
    log.info("%d of %d requests feasible", len(feasible), len(rows))


def _model_entries(cfg, h_values) -> list[dict]:
    from gompst.experiments.cases import Variant, model_path
    from gompst.planner.warmstart import model_weights_sha256

    return [
        {
            "h": int(h),
            "weights_sha256": model_weights_sha256(model_path(cfg, Variant("gompst", h, 0.5))),
        }
        for h in h_values
    ]


def run_train(cfg, out_dir: Path, results_dir: Path) -> None:
    from gompst.experiments.warmstart_data import WarmStartDataSettings
    from gompst.learn.train import file_hash
    from gompst.learn.warmstart import (
        WarmStartCard,
        environment_digest,
        path_knots,
        request_inputs,
        save_warm_start,
        start_horizon,
    )
    from gompst.learn.warmstart_train import WarmStartTrainConfig, train_warm_start
    from gompst.planner import PlannerSettings
    from gompst.planner.horizon import ruckig_horizon, ruckig_time_optimal
    from gompst.problem import load_problem_set
    from gompst.robot.model import load_robot_from_params

    data_cfg = settings(cfg, "warmstart.data", WarmStartDataSettings)
    net_cfg = settings(cfg, "warmstart.net", WarmStartTrainConfig)
    planner = settings(cfg, "planner", PlannerSettings)
    robot = load_robot_from_params(cfg)
    dataset_path = out_dir / "plans.npz"
    with np.load(dataset_path) as z:
        data = {k: z[k] for k in z.files}
    dt = planner.t_step_s
    h0 = np.array(
        [
            ruckig_horizon(
                ruckig_time_optimal(s, g, robot.qd_max, robot.qdd_max, robot.qddd_max), dt
            )
            for s, g in zip(data["start_q"], data["goal_q"], strict=True)
        ]
    )
    h_index = {int(h): k for k, h in enumerate(data_cfg.h_values)}
    model_index = np.array([h_index[int(h)] for h in data["h"]])
    n_models = len(data_cfg.h_values)
    inputs = request_inputs(
        data["start_q"], data["goal_q"], data["mass_kg"], data["d_safe"], model_index, n_models
    )
    horizon = data["horizon"]
    feasible = horizon > 0
    train = feasible & ~data["held_back"]
    knots = np.stack(
        [
            path_knots(q, int(h), net_cfg.knots) if h > 0 else np.zeros((net_cfg.knots, 6))
            for q, h in zip(data["q"], horizon, strict=True)
        ]
    )
    log_ratio = np.log(np.where(feasible, horizon, 1) / h0)
    log.info(
        "training on %d feasible plans (%d held back)",
        int(train.sum()),
        int(data["held_back"].sum()),
    )
    fit = train_warm_start(
        inputs[train], log_ratio[train], knots[train], h0[train], horizon[train], n_models, net_cfg
    )
    module = fit.module
    import torch

    with torch.no_grad():
        pred = module(torch.as_tensor(inputs, dtype=torch.float64)).numpy()
    predicted = start_horizon(h0, pred[:, 0], fit.horizon_offset_steps)
    knot_error = np.sqrt(np.mean((pred[:, 1:].reshape(knots.shape) - knots) ** 2, axis=(1, 2)))

    def figures(mask: np.ndarray) -> dict:
        if not mask.any():
            return {"plans": 0}
        err = predicted[mask] - horizon[mask]
        return {
            "plans": int(mask.sum()),
            "horizon_error_steps_median": float(np.median(err)),
            "horizon_abs_error_steps_median": float(np.median(np.abs(err))),
            "predicted_at_or_above_answer": float(np.mean(err >= 0)),
            "path_rmse_rad_median": float(np.median(knot_error[mask])),
        }

    held = feasible & data["held_back"]
    metrics = {"train": figures(train), "held_back": figures(held), "training": fit.info}
    paper = load_problem_set(cfg, robot=robot)
    environment = environment_digest(paper[0].obstacles)
    card = WarmStartCard(
        t_step_s=dt,
        knots=net_cfg.knots,
        hidden_sizes=tuple(net_cfg.hidden_sizes),
        models=tuple(_model_entries(cfg, data_cfg.h_values)),
        environment_sha256=environment,
        horizon_offset_steps=fit.horizon_offset_steps,
        normalisation={
            "input_mean": module.input_mean.tolist(),
            "input_std": module.input_std.tolist(),
            "output_mean": module.output_mean.tolist(),
            "output_std": module.output_std.tolist(),
        },
        training_data_hash=file_hash(dataset_path),
        metrics=metrics,
        training={"seed": net_cfg.seed, "epochs": net_cfg.epochs, **fit.info},
    )
    written = save_warm_start(out_dir / "model.pt", module, card)
    atomic_write_json(
        results_dir / "metrics.json",
        {"horizon_offset_steps": written.horizon_offset_steps, **metrics},
    )
    plot_horizons(horizon, predicted, train, held, results_dir / "horizon.png")
    log.info("held back: %s", metrics["held_back"])


def plot_horizons(horizon, predicted, train, held, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(5.0, 4.6))
    for mask, colour, label in ((train, "#90a4ae", "training"), (held, "#d84315", "held back")):
        ax.scatter(
            horizon[mask],
            predicted[mask],
            s=10,
            c=colour,
            alpha=0.7,
            label=f"{label} ({int(mask.sum())})",
        )
    both = np.concatenate([horizon[train | held], predicted[train | held]])
    lo, hi = (float(both.min()) - 2, float(both.max()) + 2) if both.size else (0.0, 1.0)
    ax.plot([lo, hi], [lo, hi], "k-", lw=0.8, label="predicted = planned")
    ax.set_xlabel("planned horizon H (steps of t_step)")
    ax.set_ylabel("warm start's predicted start horizon")
    ax.set_title("Learned warm start: horizon guess")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--regime", default=HEADLINE)
    parser.add_argument("step", choices=("data", "train"))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        cfg = load_params(args.params, regime=args.regime)
        out_dir = Path(get(cfg, "paths.warmstart", str))
        results_dir = Path(get(cfg, "paths.results", str)) / "warmstart"
        (run_data if args.step == "data" else run_train)(cfg, out_dir, results_dir)
    except ConfigError as exc:
        log.error("%s", exc)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
