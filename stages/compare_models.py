"""DVC stage ``compare_models``: how often each suction model predicts the cell's true outcome.

For the held-out (test-split, non-augmented) lifts of ``<paths.processed>/h{h}/test.parquet``, a
lift's truth is whether it failed (any window labelled 1). Each model scores every window:
unimodal ``‖s‖ / a_fail(m)`` and multimodal ``‖s‖ / p_m(θ)`` (newest sample of the window; > 1
predicts failure), learned ``g_θ`` of the selected model of each ``h`` (≥ 0.5 predicts failure).
A lift is predicted to fail when any of its windows is. Writes
``<paths.results>/models/comparison.{csv,md,json,png}`` and ``reliability.png`` (the learned
models' calibration on the held-out windows).

Reads ``params.yaml``: ``paths``, ``label.h_values``, ``label.t_step_s``, ``gripper``, ``object``,
``model.analytic``.
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import logging
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from gompst.config import HEADLINE, get, get_float, load_params, settings
from gompst.constraints.analytic import load_analytic_models, multimodal_ratio
from gompst.constraints.multimodal_model import SuctionDatasheet, fit_multimodal
from gompst.io import atomic_path, atomic_write_json, atomic_write_text
from gompst.learn.metrics import classification_metrics, json_safe, reliability_curve, roc_auc
from gompst.learn.modelfile import load_model
from gompst.learn.train import predict, read_windows
from gompst.robot.model import GripperSpec, ObjectSettings

log = logging.getLogger("stages.compare_models")


def newest_sample(df: pd.DataFrame, h: int) -> np.ndarray:
    return df[[f"s{h - 1}_x", f"s{h - 1}_y", f"s{h - 1}_z"]].to_numpy(dtype=float)


def analytic_scores(df: pd.DataFrame, h: int, models, sheet, grid_kw) -> dict[str, np.ndarray]:
    """Window scores (> 1 predicts failure) of the unimodal and multimodal models."""
    s = newest_sample(df, h)
    uni = np.empty(len(df))
    multi = np.empty(len(df))
    masses = df["mass_kg"].to_numpy(dtype=float)
    for m in np.unique(masses):
        rows = masses == m
        try:
            entry = models.entry(float(m))
            a_fail = float(entry["a_fail_unimodal_m_s2"])
            coeffs = np.asarray(entry["poly_coeffs_increasing_rad"])
            theta_max = float(entry["theta_max_rad"])
        except KeyError:
            fit = fit_multimodal(sheet, float(m), **grid_kw)
            a_fail, coeffs, theta_max = fit.a_fail_unimodal, fit.coeffs, fit.theta_max_rad
        uni[rows] = np.linalg.norm(s[rows], axis=1) / a_fail
        multi[rows] = multimodal_ratio(s[rows], coeffs, theta_max)
    return {"unimodal": uni, "multimodal": multi}


def lift_table(df: pd.DataFrame, score: np.ndarray, threshold: float) -> pd.DataFrame:
    """Per lift: mass, truth (failed), predicted failure, max score."""
    tmp = pd.DataFrame(
        {
            "lift_id": df["lift_id"].to_numpy(),
            "mass_kg": df["mass_kg"].to_numpy(),
            "label": df["label"].to_numpy(dtype=int),
            "score": score,
        }
    )
    g = tmp.groupby("lift_id")
    out = pd.DataFrame(
        {"mass_kg": g["mass_kg"].first(), "failed": g["label"].max(), "max_score": g["score"].max()}
    )
    out["predicted_failure"] = (out["max_score"] >= threshold).astype(int)
    return out


def plot_comparison(table: pd.DataFrame, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    models = list(table["model"])
    metrics = ["lift_accuracy", "lift_precision", "lift_recall", "window_roc_auc"]
    width = 0.8 / len(metrics)
    x = np.arange(len(models))
    for k, m in enumerate(metrics):
        vals = table[m].to_numpy(dtype=float)
        ax.bar(x + (k - 1.5) * width, np.nan_to_num(vals), width, label=m.replace("_", " "))
    ax.set_xticks(x, models, fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("fraction")
    n = int(table["n_lifts"].iloc[0]) if len(table) else 0
    ax.set_title(f"Held-out lifts: model prediction vs the cell's outcome ({n} lifts)", fontsize=9)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=4, frameon=False)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def plot_reliability(curves: dict[str, object], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(4.2, 4.0))
    ax.plot([0, 1], [0, 1], "k:", lw=0.8, label="perfectly calibrated")
    for name, rel in curves.items():
        ok = rel.count > 0
        ax.plot(rel.mean_predicted[ok], rel.observed_rate[ok], "o-", ms=3, label=name)
    ax.set_xlabel("predicted failure probability g_θ")
    ax.set_ylabel("observed failure rate")
    ax.set_title("Reliability on held-out windows", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml", help="composed parameter file")
    parser.add_argument(
        "--regime", default=HEADLINE, help="regime of experiment.regimes (default: headline)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    params = load_params(args.params, regime=args.regime)
    processed = Path(get(params, "paths.processed", str))
    models_dir = Path(get(params, "paths.models", str))
    results = Path(get(params, "paths.results", str)) / "models"
    h_values = [int(h) for h in get(params, "label.h_values", list)]
    t_step = get_float(params, "label.t_step_s", minimum=1e-4)
    grid_kw = {
        "theta_max_deg": get_float(params, "model.analytic.theta_max_deg"),
        "n_theta": int(get(params, "model.analytic.n_theta", int)),
        "a_grid_max": get_float(params, "model.analytic.a_grid_max_m_s2"),
        "a_grid_step": get_float(params, "model.analytic.a_grid_step_m_s2"),
        "azimuths_deg": tuple(float(a) for a in get(params, "model.analytic.azimuths_deg", list)),
        "order": int(get(params, "model.analytic.poly_order", int)),
    }
    analytic = load_analytic_models(Path(get(params, "paths.analytic", str)) / "analytic.json")
    # the analytic models' own vacuum (the stage `analytic` may have measured it from the logs)
    sheet = SuctionDatasheet.from_settings(
        settings(params, "gripper", GripperSpec), settings(params, "object", ObjectSettings)
    ).with_vacuum(float(analytic.source["vacuum_kpa_gauge"]))

    tests = {}
    for h in h_values:
        df = read_windows(processed / f"h{h}" / "test.parquet", h)
        tests[h] = df[~df["augmented"].astype(bool)].reset_index(drop=True)
    h_an = min(h_values)
    scored: dict[str, tuple[pd.DataFrame, np.ndarray, float]] = {}
    for name, score in analytic_scores(tests[h_an], h_an, analytic, sheet, grid_kw).items():
        df = tests[h_an]
        scored[name] = (df, score, 1.0)
    curves = {}
    for h in h_values:
        loaded = load_model(
            models_dir / f"h{h}" / "model.pt", expected_h=h, expected_t_step_s=t_step
        )
        p = predict(loaded.module, tests[h])
        scored[f"learned h={h}"] = (tests[h], p, 0.5)
        curves[f"learned h={h}"] = reliability_curve(tests[h]["label"].to_numpy(), p)

    lift_sets = [set(df["lift_id"]) for df, *_ in scored.values()]
    common = set.intersection(*lift_sets)
    rows, per_mass = [], []
    for name, (df, score, thr) in scored.items():
        lifts = lift_table(df, score, thr)
        lifts = lifts[lifts.index.isin(common)]
        m = classification_metrics(lifts["failed"], lifts["predicted_failure"].astype(float))
        rows.append(
            {
                "model": name,
                "n_lifts": m["n"],
                "n_failed_lifts": m["n_positive"],
                "lift_accuracy": m["accuracy"],
                "lift_precision": m["precision"],
                "lift_recall": m["recall"],
                "lift_false_alarm_rate": 1 - m["specificity"],
                "window_roc_auc": roc_auc(df["label"].to_numpy(), score),
            }
        )
        for mass, grp in lifts.groupby("mass_kg"):
            per_mass.append(
                {
                    "model": name,
                    "mass_kg": float(mass),
                    "n_lifts": len(grp),
                    "lift_accuracy": float((grp["failed"] == grp["predicted_failure"]).mean()),
                }
            )
    table = pd.DataFrame(rows)
    mass_table = pd.DataFrame(per_mass)
    atomic_write_text(results / "comparison.csv", table.to_csv(index=False, float_format="%.4f"))
    atomic_write_text(
        results / "comparison_by_mass.csv", mass_table.to_csv(index=False, float_format="%.4f")
    )
    md = ["| model | lifts | failed | accuracy | precision | recall | false alarms | AUC |"]
    md.append("|---|---|---|---|---|---|---|---|")
    for r in rows:
        md.append(
            f"| {r['model']} | {r['n_lifts']} | {r['n_failed_lifts']} | {r['lift_accuracy']:.3f} "
            f"| {r['lift_precision']:.3f} | {r['lift_recall']:.3f} "
            f"| {r['lift_false_alarm_rate']:.3f} | {r['window_roc_auc']:.3f} |"
        )
    atomic_write_text(results / "comparison.md", "\n".join(md) + "\n")
    atomic_write_json(
        results / "comparison.json",
        json_safe({r["model"]: {k: v for k, v in r.items() if k != "model"} for r in rows}),
    )
    plot_comparison(table, results / "comparison.png")
    plot_reliability(curves, results / "reliability.png")
    log.info("\n%s", "\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
