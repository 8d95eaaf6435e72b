"""DVC stage ``label``: interim tables → ``data/processed/h{h}/{train,test}.parquet``.

Reads ``params.yaml`` (``paths``, ``label``, ``ingest.{pressure,joint}_rate_hz``); writes the window
tables per ``h``, ``<paths.processed>/lifts.csv`` (per-lift detection and split),
``<paths.processed>/summary.json`` and ``<paths.results>/data/label_summary.json`` (DVC metrics:
counts per label, mass and split; detection accuracy against the cell's truth when known).
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import logging
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from gompst.config import HEADLINE, get, get_float, load_params, settings
from gompst.data.label import LabelSettings, detection_accuracy, label_dataset, summary_counts
from gompst.io import atomic_path, atomic_write_json

log = logging.getLogger("stages.label")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml", help="composed parameter file")
    parser.add_argument(
        "--regime", default=HEADLINE, help="regime of experiment.regimes (default: headline)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    params = load_params(args.params, regime=args.regime)
    interim = Path(get(params, "paths.interim", str))
    processed = Path(get(params, "paths.processed", str))
    results = Path(get(params, "paths.results", str)) / "data"
    label = settings(params, "label", LabelSettings)
    t_step = label.t_step_s
    h_values = list(label.h_values)
    detector = label.detector
    augment_cfg = label.augment
    rng = np.random.default_rng(label.seed)

    samples = pd.read_parquet(interim / "samples.parquet")
    pressure = pd.read_parquet(interim / "pressure.parquet")
    lifts = pd.read_parquet(interim / "lifts.parquet")
    if lifts.empty:
        log.error("%s: no ingested lifts", interim / "lifts.parquet")
        return 1
    detections, tables = label_dataset(
        samples,
        pressure,
        lifts,
        h_values,
        t_step,
        detector,
        label.train_fraction,
        augment_cfg,
        rng,
    )
    for h, splits in tables.items():
        for split, df in splits.items():
            with atomic_path(processed / f"h{h}" / f"{split}.parquet") as tmp:
                df.to_parquet(tmp, index=False)
    with atomic_path(processed / "lifts.csv") as tmp:
        detections.to_csv(tmp, index=False)

    pressure_period = 1.0 / get_float(params, "ingest.pressure_rate_hz")
    status = detections["status"].value_counts()
    summary = {
        "t_step_s": t_step,
        "lifts": {
            "total": len(detections),
            **{f"detected_{k}": int(v) for k, v in status.sort_index().items()},
            "train": int((detections["split"] == "train").sum()),
            "test": int((detections["split"] == "test").sum()),
            "per_mass": {
                f"{m:g}": {"lifts": len(g), "failed": int(g["failed"].sum())}
                for m, g in detections.groupby("mass_kg")
            },
        },
        "windows": {f"h{h}": summary_counts(splits) for h, splits in tables.items()},
    }
    joint_period = 1.0 / get_float(params, "ingest.joint_rate_hz")
    accuracy = detection_accuracy(detections, pressure_period, t_step, joint_period)
    if accuracy is not None:
        summary["detection"] = accuracy
    atomic_write_json(processed / "summary.json", summary)
    atomic_write_json(results / "label_summary.json", summary)
    log.info("labelled %d lifts (%s)", len(detections), {k: int(v) for k, v in status.items()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
