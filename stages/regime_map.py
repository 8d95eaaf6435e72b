"""DVC stage ``regime_map``: the chain at a reduced scale at every level between two regimes.

    python stages/regime_map.py [--levels K]

For each level of ``experiment.regime_map`` (:mod:`gompst.experiments.regime_map`) writes the
level's parameters to ``<paths.regime_map>/level<k>/params.yaml`` and runs the pipeline's own
stage scripts on them — collect, ingest, label, train + select (every h and architecture of the
level's scale), analytic, plan (Table 1), evaluate — then summarises the level's Table 1. Writes
``<paths.results_root>/regime_map.csv`` (one row per level and method) and ``regime_map.png``.
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import logging
import os
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import yaml
from omegaconf import OmegaConf

from gompst.config import get, load_params, regime_view
from gompst.data.label import StaticVacuum
from gompst.experiments import figures
from gompst.experiments.cases import build_cases
from gompst.experiments.regime_map import (
    RegimeMapSettings,
    concat_levels,
    level_name,
    level_params,
    level_summary,
)
from gompst.experiments.report import summarise, to_csv
from gompst.io import atomic_path, atomic_write_text

log = logging.getLogger("stages.regime_map")
STAGES = Path(__file__).resolve().parent


def _run(args: list[str]) -> None:
    cmd = [sys.executable, str(STAGES / args[0]), *args[1:]]
    started = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy(), check=False)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-4000:]}")
    log.info("  %-40s %6.1f s", " ".join(args[:2]), time.perf_counter() - started)


def run_level(raw: dict, settings: RegimeMapSettings, k: int, root: Path) -> pd.DataFrame:
    """Run level ``k``'s chain; its summary rows (:func:`level_summary`)."""
    name = level_name(k)
    params = level_params(raw, settings, k, str(root))
    folder = root / name
    folder.mkdir(parents=True, exist_ok=True)
    params_file = folder / "params.yaml"
    with atomic_path(params_file) as tmp:
        tmp.write_text(yaml.safe_dump(params, sort_keys=False), encoding="utf-8")
    view = regime_view(params, name)
    common = ["--params", str(params_file), "--regime", name]
    _run(["collect.py", *common])
    _run(["ingest.py", *common])
    _run(["label.py", *common])
    for h in get(view, "label.h_values", list):
        for arch in get(view, "model.architectures", list):
            _run(["train.py", *common, "train", "--h", str(h), "--arch", str(arch)])
        _run(["train.py", *common, "select", "--h", str(h)])
    _run(["analytic.py", *common])
    _run(["plan.py", "--kind", "table", *common])
    _run(["evaluate.py", *common])
    cases = build_cases(view)
    plans = pd.read_csv(Path(get(view, "paths.plans", str)) / "table.csv")
    trials = pd.read_csv(Path(get(view, "paths.evaluation", str)) / "trials.csv")
    table = summarise(cases, plans, trials)
    atomic_write_text(folder / "table1.csv", to_csv(table))
    lifts = Path(get(view, "paths.processed", str)) / "lifts.csv"
    vacuum = StaticVacuum.from_detections(pd.read_csv(lifts), str(lifts))
    t = settings.fractions()[k]
    return level_summary(k, t, vacuum.median_kpa, pd.read_csv(folder / "table1.csv"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml", help="composed parameter file")
    parser.add_argument("--levels", type=int, default=None, help="override regime_map.levels")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    raw_cfg = load_params(args.params, regime=None)
    settings = RegimeMapSettings.from_config(raw_cfg)
    if args.levels is not None:
        settings = RegimeMapSettings(
            settings.source, settings.target, args.levels, settings.overrides
        )
    raw = OmegaConf.to_container(raw_cfg, resolve=True)
    root = Path(get(raw_cfg, "paths.regime_map", str))
    started = time.perf_counter()
    summaries = []
    for k in range(settings.levels):
        log.info("level %d of %d (t = %.2f)", k + 1, settings.levels, settings.fractions()[k])
        summaries.append(run_level(raw, settings, k, root))  # type: ignore[arg-type]
    table = concat_levels(summaries)
    out = Path(get(raw_cfg, "paths.results_root", str))
    atomic_write_text(out / "regime_map.csv", table.to_csv(index=False, float_format="%.6g"))
    figures.regime_map(table, settings.source, settings.target, out / "regime_map.png")
    log.info("regime map: %d levels in %.0f s", settings.levels, time.perf_counter() - started)
    return 0


if __name__ == "__main__":
    sys.exit(main())
