"""Faces and approximation error of the ``uod-toppra-multimodal`` suction polytope per mass.

    python benchmarks/tools/suction_polytope.py [--regime paper] [--analytic PATH]

For each mass of the regime's analytic model file (default ``{paths.analytic}/analytic.json``,
the one the plan stage uses) builds :class:`gompst.constraints.suction_polytope.SuctionPolytope`
with ``planner.uod_toppra.polytope_polar`` × ``polytope_azimuths`` and prints its number of
faces, its largest radial shortfall against the multimodal model ``p(θ)``, its volume over the
model region's and the build time (the figures of docs/planner.md).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from gompst.config import REPO_ROOT, get, load_params, settings
from gompst.constraints.analytic import load_analytic_models
from gompst.constraints.suction_polytope import SuctionPolytope
from gompst.planner import PlannerSettings


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--regime", default="headline")
    ap.add_argument("--analytic", type=Path, default=None, help="analytic model file (.json)")
    args = ap.parse_args()
    params = load_params(REPO_ROOT / "params.yaml", regime=args.regime)
    cfg = settings(params, "planner", PlannerSettings).uod_toppra
    path = args.analytic or Path(get(params, "paths.analytic", str)) / "analytic.json"
    models = load_analytic_models(path)
    print(f"{path}: {cfg.polytope_polar} meridian rays x {cfg.polytope_azimuths} per ring")
    print("mass [kg]  faces  radial error  volume fraction  build [s]")
    for mass in sorted(models.entries):
        entry = models.entry(mass)
        t0 = time.perf_counter()
        poly = SuctionPolytope.inscribed(
            entry["poly_coeffs_increasing_rad"],
            entry["theta_max_rad"],
            n_polar=cfg.polytope_polar,
            azimuths=cfg.polytope_azimuths,
        )
        build = time.perf_counter() - t0
        print(
            f"{mass:9.2f}  {poly.n_faces:5d}  {100 * poly.radial_error:10.2f} %  "
            f"{100 * poly.volume_fraction:13.1f} %  {build:9.3f}"
        )


if __name__ == "__main__":
    main()
