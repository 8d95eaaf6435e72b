"""DVC stage `media`: the example problem as a three-panel video and two multi-exposure stills.

    python stages/media.py

Renders one regime (``--regime``; default the headline, the first of ``experiment.regimes``).
Reads params.yaml (media, experiment.example, experiment.seed, planner.h/d_safe, the regime's
cell, robot, gripper, object, paths), ``{paths.plans}/table.csv`` + the example trajectories,
``{paths.evaluation}/trials.csv`` (the rendered trials must match it) and the headline learned
model. Writes ``{paths.media}/example.mp4`` (DVC-cached, not in git),
``{paths.results}/media/still_jgomp.png``, ``still_gompst_headline.png`` and ``media.json``.
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
from gompst.gl import prefer_headless_gl

prefer_headless_gl()  # before mujoco is imported (offscreen rendering)

import argparse  # noqa: E402
import logging  # noqa: E402
from pathlib import Path  # noqa: E402

import pandas as pd  # noqa: E402

from gompst.config import HEADLINE, get, load_params  # noqa: E402
from gompst.experiments.media import VIDEO_NAME, render_media  # noqa: E402
from gompst.io import atomic_write_json  # noqa: E402

logger = logging.getLogger("stages.media")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument(
        "--regime", default=HEADLINE, help="regime of experiment.regimes (default: headline)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("OpenGL").setLevel(logging.WARNING)  # its import notes are not ours
    cfg = load_params(args.params, regime=args.regime)
    plans = pd.read_csv(Path(get(cfg, "paths.plans", str)) / "table.csv")
    trials = pd.read_csv(Path(get(cfg, "paths.evaluation", str)) / "trials.csv")
    results = Path(get(cfg, "paths.results", str)) / "media"
    video = Path(get(cfg, "paths.media", str)) / VIDEO_NAME
    summary = render_media(cfg, plans, trials, video, results)
    atomic_write_json(results / "media.json", summary)
    logger.info(
        "%s: %d frames, %d bytes; runs %s",
        video,
        summary["video"]["frames"],
        summary["video"]["bytes"],
        [(r["variant"], r["outcome"]) for r in summary["runs"]],
    )


if __name__ == "__main__":
    main()
