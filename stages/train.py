"""DVC stages ``train@{h}-{arch}`` and ``select_model@{h}`` (see :mod:`gompst.learn.train`).

``train --h H --arch A``: trains g_θ on ``<paths.processed>/h{H}/train.parquet`` and evaluates it
on the held-out ``test.parquet``; writes ``<paths.models>/sweep/h{H}/{A}/model.{pt,json}`` and
``<paths.results>/models/sweep/h{H}/{A}/{metrics.json, training_curve.csv, reliability.csv}``.

``select --h H``: among the architectures of ``model.architectures``, copies the one with the
lowest *validation* loss to ``<paths.models>/h{H}/model.{pt,json}`` (the planner's model) and
writes ``<paths.results>/models/h{H}_selected.json``.

Reads ``params.yaml``: ``paths``, ``label.t_step_s``, ``model.*``, ``seed``.
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import csv
import io
import logging
import shutil
import sys
from pathlib import Path

import torch

from gompst.config import HEADLINE, get, get_float, get_int, load_params
from gompst.io import atomic_write_json, atomic_write_text
from gompst.learn.metrics import json_safe
from gompst.learn.modelfile import load_model
from gompst.learn.train import TrainConfig, parse_architecture, train_and_save

log = logging.getLogger("stages.train")


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return buf.getvalue()


def run_train(params, h: int, arch: str) -> int:
    torch.set_num_threads(get_int(params, "model.threads", minimum=1))
    torch.use_deterministic_algorithms(True)
    processed = Path(get(params, "paths.processed", str)) / f"h{h}"
    name = f"h{h}/{arch}"
    out_model = Path(get(params, "paths.models", str)) / "sweep" / name / "model.pt"
    out_results = Path(get(params, "paths.results", str)) / "models" / "sweep" / name
    config = TrainConfig(
        h=h,
        hidden_sizes=parse_architecture(arch),
        epochs=get_int(params, "model.epochs", minimum=1),
        batch_size=get_int(params, "model.batch_size", minimum=1),
        learning_rate=get_float(params, "model.learning_rate", minimum=0.0),
        weight_decay=get_float(params, "model.weight_decay", minimum=0.0),
        validation_fraction=get_float(params, "model.validation_fraction", 0.0, 0.9),
        patience=get_int(params, "model.patience", minimum=1),
        seed=get_int(params, "seed"),
    )
    t_step = get_float(params, "label.t_step_s", minimum=1e-4)
    card, result, metrics = train_and_save(
        processed / "train.parquet", processed / "test.parquet", config, t_step, out_model
    )
    summary = {k: v for k, v in metrics.items() if k != "reliability"}
    atomic_write_json(
        out_results / "metrics.json",
        json_safe({"h": h, "architecture": arch, "test": summary, "training": card.training}),
    )
    atomic_write_text(out_results / "training_curve.csv", _csv(json_safe(result.history)))
    atomic_write_text(out_results / "reliability.csv", _csv(metrics["reliability"]))
    log.info(
        "%s: test AUC %.3f acc %.3f precision %.3f recall %.3f (best epoch %d)",
        name,
        summary["roc_auc"],
        summary["accuracy"],
        summary["precision"],
        summary["recall"],
        result.best_epoch,
    )
    return 0


def run_select(params, h: int) -> int:
    models = Path(get(params, "paths.models", str))
    t_step = get_float(params, "label.t_step_s", minimum=1e-4)
    candidates = []
    for arch in get(params, "model.architectures", list):
        path = models / "sweep" / f"h{h}" / str(arch) / "model.pt"
        loaded = load_model(path, expected_h=h, expected_t_step_s=t_step)
        candidates.append((float(loaded.card.metrics["validation_loss"]), str(arch), path))
    candidates.sort()
    val_loss, arch, path = candidates[0]
    target = models / f"h{h}" / "model.pt"
    target.parent.mkdir(parents=True, exist_ok=True)
    for src, dst in ((path, target), (path.with_suffix(".json"), target.with_suffix(".json"))):
        tmp = dst.with_name(f".{dst.name}.tmp")
        shutil.copyfile(src, tmp)
        tmp.replace(dst)
    load_model(target, expected_h=h, expected_t_step_s=t_step)  # the copy is valid
    card = load_model(target).card
    atomic_write_json(
        Path(get(params, "paths.results", str)) / "models" / f"h{h}_selected.json",
        json_safe(
            {
                "h": h,
                "architecture": arch,
                "validation_loss": val_loss,
                "candidates": {a: v for v, a, _ in candidates},
                "test": card.metrics["test"],
            }
        ),
    )
    log.info("h=%d: selected %s (validation loss %.4f)", h, arch, val_loss)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml", help="composed parameter file")
    parser.add_argument(
        "--regime", default=HEADLINE, help="regime of experiment.regimes (default: headline)"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p_train = sub.add_parser("train", help="train one (h, architecture) of the sweep")
    p_train.add_argument("--h", type=int, required=True)
    p_train.add_argument("--arch", required=True)
    p_select = sub.add_parser("select", help="select the planner's model for one h")
    p_select.add_argument("--h", type=int, required=True)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    params = load_params(args.params, regime=args.regime)
    if args.command == "train":
        return run_train(params, args.h, args.arch)
    return run_select(params, args.h)


if __name__ == "__main__":
    sys.exit(main())
