"""Label agreement on the virtual cell: does the pressure rule find the cell's true separation?

Runs seeded lifts near the failure boundary (masses 1.3–2.0 kg, grasp angles 0/45/90°, two jerk
limits, ``a_max`` from just below to well above the boundary) through
:meth:`gompst.cell.lift.LiftRunner.run` with raw logs, ingests them (``gompst.data.ingest``) and
runs the configured loss detector (``gompst.data.label``, ``label.detector``), then reports
:func:`gompst.data.label.detection_accuracy` — the fraction of failed lifts whose detected loss
time is within 2 pressure periods (12 ms) of the cell's true separation (``t_fail_s``: the grasp
is lost, no cup holding) — and the distribution of the error. Writes
``results/cell/label_agreement.json``. Usage (~1–2 min on one core)::

    python stages/cell_label_check.py [--params P] [--out results/cell] [--lifts-per-cell 4]
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import logging
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gompst.cell.lift import LiftRequest, LiftRunner
from gompst.config import HEADLINE, load_params, settings
from gompst.data.ingest import IngestConfig, ingest_directories
from gompst.data.label import LossDetector, detect_all, detection_accuracy
from gompst.io import atomic_write_json
from gompst.robot.model import load_robot_from_params

log = logging.getLogger("cell_label_check")

MASSES = (1.3, 1.5, 1.7, 2.0)
ANGLES = (0.0, 45.0, 90.0)
J_VALUES = (150.0, 2000.0)
# a_max multiples of a rough boundary estimate (specific-force budget ~ holding force / mass)
FACTORS = (0.8, 1.0, 1.25, 1.6)
SEED = 20261215


def boundary_guess(mass_kg: float, angle_deg: float) -> float:
    """Rough lowest failing a_max [m/s²] (from the calibration's boundary table: ~24 m/s² for
    1.3 kg top-down down to ~4 m/s² for 2.0 kg side grasps), interpolated in angle."""
    top = {1.3: 24.0, 1.5: 16.0, 1.7: 12.0, 2.0: 7.0}[mass_kg]
    side = {1.3: 12.0, 1.5: 9.0, 1.7: 6.0, 2.0: 4.0}[mass_kg]
    w = angle_deg / 90.0
    return (1.0 - w) * top + w * side


def requests(per_cell: int, rng: np.random.Generator) -> list[LiftRequest]:
    out = []
    for mass in MASSES:
        for angle in ANGLES:
            for j in J_VALUES:
                for f in FACTORS[:per_cell]:
                    a = round(boundary_guess(mass, angle) * f * rng.uniform(0.95, 1.05), 3)
                    out.append(LiftRequest(mass, angle, a, j, int(rng.integers(0, 2**31))))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    parser.add_argument(
        "--regime", default=HEADLINE, help="regime of experiment.regimes (default: headline)"
    )
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--lifts-per-cell", type=int, default=len(FACTORS))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    params = load_params(args.params, regime=args.regime)
    out_dir = args.out or Path(params.paths.results) / "cell"
    robot = load_robot_from_params(params)
    runner = LiftRunner.from_params(robot, params)
    reqs = requests(args.lifts_per_cell, np.random.default_rng(SEED))
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for req in reqs:
            runner.run(req, log_dir=tmp)
        ingest_cfg = settings(params, "ingest", IngestConfig, robot_name=str(params.robot.name))
        ingested = ingest_directories([Path(tmp)], robot, ingest_cfg)
    if ingested.n_rejected:
        raise RuntimeError(f"ingest rejected cell logs: {ingested.rejected['reason'].tolist()}")
    detector = settings(params, "label.detector", LossDetector)
    det = detect_all(ingested.pressure, ingested.lifts, detector)
    period = 1.0 / float(params.cell.sensor.rate_hz)
    acc = detection_accuracy(det, period, float(params.label.t_step_s))
    failed = det[det["truth_failed"].astype(bool) & det["failed"]]
    err_ms = 1e3 * (failed["t_loss_s"] - failed["truth_t_fail_s"]).to_numpy()
    report = {
        "command": "python stages/cell_label_check.py",
        "n_lifts": len(reqs),
        "detection": acc,
        "error_ms_percentiles": {
            str(q): float(np.percentile(err_ms, q)) for q in (0, 5, 25, 50, 75, 95, 100)
        },
        "wall_time_s": round(time.perf_counter() - t0, 1),
    }
    atomic_write_json(out_dir / "label_agreement.json", report)
    log.info(
        "%d lifts, %d failed: within 12 ms of the true separation %.3f (median error %.1f ms)",
        len(reqs),
        acc["n_true_failures"],
        acc["vs_separation"]["within_2_pressure_periods"],
        float(np.median(err_ms)),
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
