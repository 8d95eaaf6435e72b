"""DVC stage ``collect``: the boundary search in the virtual cell → ``data/raw/`` raw logs.

``experiment.cell_backend: ur`` runs it on a UR arm instead (:class:`gompst.hardware.collection.
URLift`, docs/hardware.md).

Reads ``params.yaml`` (``collect``, ``cell``, ``robot``, ``gripper``, ``object``,
``label.detector``, ``paths``; where the walks run: ``experiment.backend``, ``ray``); writes
one raw-log folder per lift under ``<paths.raw>`` (the folder is replaced as a whole,
atomically), the lift table ``<paths.collect_table>``, and
``<paths.results>/data/{collect_grid.csv, collect_grid.png, collect_summary.json}``.
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import dataclasses
import logging
import sys
from pathlib import Path

from omegaconf import OmegaConf

from gompst.cell.collection import CellLift
from gompst.config import HEADLINE, get, load_params, settings
from gompst.data.collect import CollectConfig, collect_and_record, plot_grid
from gompst.hardware.collection import URLift, cell_backend
from gompst.io import atomic_directory, atomic_path, atomic_write_json
from gompst.parallel import backend_from_config

log = logging.getLogger("stages.collect")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml", help="composed parameter file")
    parser.add_argument(
        "--regime", default=HEADLINE, help="regime of experiment.regimes (default: headline)"
    )
    parser.add_argument("--workers", type=int, default=None, help="override collect.workers")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    params = load_params(args.params, regime=args.regime)
    cfg = settings(params, "collect", CollectConfig)
    if args.workers is not None:
        cfg = dataclasses.replace(cfg, workers=args.workers)
    backend = backend_from_config(params, cfg.workers)
    plain = OmegaConf.to_container(params, resolve=True)
    raw_root = Path(get(params, "paths.raw", str))
    results = Path(get(params, "paths.results", str)) / "data"
    if cell_backend(params) == "ur":  # the real arm (docs/hardware.md): one arm, one worker
        if cfg.workers != 1 or get(params, "experiment.backend", str) != "local":
            raise SystemExit(
                "experiment.cell_backend: ur needs collect.workers: 1 and experiment.backend: "
                "local (one arm)"
            )
        lift_fn = URLift(plain)  # type: ignore[arg-type]
    else:
        lift_fn = CellLift(plain)  # type: ignore[arg-type]
    with atomic_directory(raw_root) as tmp:
        lifts, grid, summary = collect_and_record(cfg, tmp, lift_fn, backend=backend)
    with atomic_path(get(params, "paths.collect_table", str)) as tmp_csv:
        lifts.to_csv(tmp_csv, index=False)
    with atomic_path(results / "collect_grid.csv") as tmp_csv:
        grid.to_csv(tmp_csv, index=False)
    plot_grid(lifts, cfg, results / "collect_grid.png")
    atomic_write_json(results / "collect_summary.json", summary)
    log.info(
        "%d lifts (%d failed) in %.1f s with %d workers",
        summary["lifts"],
        summary["failed"],
        summary["wall_s"],
        cfg.workers,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
