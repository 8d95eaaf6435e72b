"""DVC stage ``ingest``: raw-log folders → ``data/interim/`` (see :mod:`gompst.data.ingest`).

Reads ``params.yaml`` (``paths``, ``robot``, ``gripper``, ``ingest``); writes
``<paths.interim>/{samples,pressure,lifts}.parquet``, ``rejected.csv``, ``filter_error.csv``,
``summary.json`` and ``<paths.results>/data/ingest_summary.json`` (DVC metrics).
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import json
import logging
import sys
from pathlib import Path

from gompst.config import HEADLINE, ConfigError, get, load_params, settings
from gompst.data.ingest import (
    IngestConfig,
    IngestInputError,
    filter_sweep,
    ingest_directories,
    write_interim,
)
from gompst.io import atomic_write_json
from gompst.robot.model import load_robot_from_params

log = logging.getLogger("stages.ingest")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml", help="composed parameter file")
    parser.add_argument(
        "--regime", default=HEADLINE, help="regime of experiment.regimes (default: headline)"
    )
    parser.add_argument(
        "--filter-sweep",
        action="store_true",
        help="only print the differentiation error of several Savitzky-Golay settings on the "
        "logs with ground truth (virtual cell) as JSON; writes nothing",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        params = load_params(args.params, regime=args.regime)
        robot = load_robot_from_params(params)
        cfg = settings(params, "ingest", IngestConfig, robot_name=get(params, "robot.name", str))
        roots = [Path(r) for r in cfg.raw_roots]
        if args.filter_sweep:
            print(json.dumps(filter_sweep(roots, robot, cfg), indent=1))
            return 0
        result = ingest_directories(roots, robot, cfg, progress=True)
    except (ConfigError, IngestInputError) as exc:
        log.error("%s: %s", args.params, exc)
        return 2
    summary = write_interim(result, get(params, "paths.interim", str), cfg)
    results_dir = Path(get(params, "paths.results", str)) / "data"
    atomic_write_json(results_dir / "ingest_summary.json", summary)
    log.info("accepted %d lifts, rejected %d", result.n_accepted, result.n_rejected)
    if result.n_accepted == 0:
        log.error("no lift accepted from %s: see rejected.csv", [str(r) for r in roots])
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
