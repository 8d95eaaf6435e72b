"""DVC stage ``analytic``: the GOMP-FIT unimodal and multimodal suction models (paper §4.4).

Reads only the datasheet groups of ``params.yaml`` (``gripper``, ``object``; never ``cell``),
``model.analytic`` and, with ``model.analytic.vacuum: logs`` (the default), the per-lift
detection table ``<paths.processed>/lifts.csv`` of ``label``: the cup vacuum of the models is
then the static level the pressure sensor read at rest in the collected logs (median over the
grasped lifts), as a lab would measure it, not the datasheet's ``gripper.vacuum_kpa_gauge``
(``vacuum: datasheet``); μ and the geometry stay datasheet values. For every mass of
``object.all_masses_kg`` solves the rigid-cup model on a
(θ, ‖s‖) grid (:func:`gompst.constraints.multimodal_model.fit_multimodal`) and writes
``<paths.analytic>/analytic.json`` (the planner's file), ``<paths.results>/models/analytic.json``
(the same numbers, committed) and ``<paths.results>/models/a_v_theta.png``.
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import logging
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from gompst.config import HEADLINE, ConfigError, get, get_float, get_int, load_params, settings
from gompst.constraints.analytic import save_analytic_models
from gompst.constraints.multimodal_model import (
    SuctionDatasheet,
    fit_multimodal,
    load_vectors,
    solve_quasi_static,
)
from gompst.data.label import StaticVacuum
from gompst.io import atomic_path
from gompst.robot.model import GripperSpec, ObjectSettings

log = logging.getLogger("stages.analytic")


def plot_a_v_theta(sheet: SuctionDatasheet, fits, path: Path, show_mass: float) -> None:
    """Boundary points, failure-mode regions (one mass) and the 4th-order fits (all masses)."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    fit = min(fits, key=lambda f: abs(f.mass_kg - show_mass))
    th_deg = np.degrees(fit.theta_rad)
    # Failure regions of the shown mass on a coarse grid (worst azimuth 45° for moments).
    tg, ag = np.meshgrid(np.radians(np.linspace(0, th_deg[-1], 61)), np.linspace(1, 80, 80))
    sol = solve_quasi_static(sheet, fit.mass_kg, load_vectors(tg, ag, math.radians(45)))
    for mask, colour, label in (
        (sol.held, "#a5d6a7", "held"),
        (sol.sliding, "#ffcc80", "sliding"),
        (sol.moment_imbalance & ~sol.sliding, "#b39ddb", "moment imbalance"),
        (sol.force_imbalance, "#ef9a9a", "force imbalance"),
    ):
        if mask.any():
            ax.scatter(np.degrees(tg[mask]), ag[mask], s=2, c=colour, alpha=0.25, label=f"{label}")
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, len(fits)))
    for f, colour in zip(fits, colours, strict=True):
        th = np.degrees(f.theta_rad)
        (line,) = ax.plot(
            th,
            np.polynomial.polynomial.polyval(f.theta_rad, f.coeffs),
            lw=1.5,
            color=colour,
            label=f"p(θ) fit, m = {f.mass_kg:g} kg",
        )
        ax.plot(th[::4], f.boundary[::4], "o", ms=2.5, color=line.get_color())
        ax.axhline(f.a_fail_unimodal, color=line.get_color(), lw=0.6, ls=":")
    ax.set_xlabel("θ: angle between specific force s and suction normal n_obj [deg]")
    ax.set_ylabel("‖s‖ at grasp failure [m/s²]")
    ax.set_ylim(0, 80)
    ax.set_title(
        f"Multimodal rigid-cup model (dots: solved boundary; dotted: unimodal a_fail)\n"
        f"regions shown for m = {fit.mass_kg:g} kg",
        fontsize=9,
    )
    ax.legend(fontsize=6, loc="upper left", markerscale=4, ncol=2)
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
    datasheet = SuctionDatasheet.from_settings(
        settings(params, "gripper", GripperSpec), settings(params, "object", ObjectSettings)
    )
    vacuum_source = get(params, "model.analytic.vacuum", str)
    measured = None
    if vacuum_source == "logs":
        lifts_csv = Path(get(params, "paths.processed", str)) / "lifts.csv"
        measured = StaticVacuum.from_detections(pd.read_csv(lifts_csv), str(lifts_csv))
        sheet = datasheet.with_vacuum(measured.median_kpa)
    elif vacuum_source == "datasheet":
        sheet = datasheet
    else:
        raise ConfigError(
            "config key 'model.analytic.vacuum' must be 'logs' or 'datasheet', "
            f"got {vacuum_source!r}"
        )
    masses = [float(m) for m in get(params, "object.all_masses_kg", list)]
    kw = {
        "theta_max_deg": get_float(params, "model.analytic.theta_max_deg", 1.0, 180.0),
        "n_theta": get_int(params, "model.analytic.n_theta", minimum=6),
        "a_grid_max": get_float(params, "model.analytic.a_grid_max_m_s2", minimum=1.0),
        "a_grid_step": get_float(params, "model.analytic.a_grid_step_m_s2", minimum=1e-4),
        "azimuths_deg": tuple(float(a) for a in get(params, "model.analytic.azimuths_deg", list)),
        "order": get_int(params, "model.analytic.poly_order", minimum=1),
    }
    fits = [fit_multimodal(sheet, m, **kw) for m in masses]
    source = {
        "model": "quasi-static rigid-cup, paper eqs. (1)-(6), minimum-norm normal forces",
        "suction_force_per_cup_n": sheet.suction_force_per_cup_n,
        "n_cups": sheet.n_cups,
        "friction_mu": sheet.friction_mu,
        "vacuum_kpa_gauge": sheet.vacuum_kpa_gauge,
        "vacuum_source": vacuum_source,
        "datasheet_vacuum_kpa_gauge": datasheet.vacuum_kpa_gauge,
        "measured_static_vacuum_kpa": None if measured is None else measured.to_json(),
        "cup_area_m2": sheet.cup_area_m2,
        "grid": kw,
    }
    save_analytic_models(Path(get(params, "paths.analytic", str)) / "analytic.json", fits, source)
    results = Path(get(params, "paths.results", str)) / "models"
    save_analytic_models(results / "analytic.json", fits, source)
    default_mass = get_float(params, "object.default_mass_kg", minimum=0.0)
    plot_a_v_theta(sheet, fits, results / "a_v_theta.png", default_mass)
    for f in fits:
        log.info(
            "m=%.2f kg: a_fail %.2f m/s², min boundary %.2f m/s² at %.0f°, fit residual %.3f",
            f.mass_kg,
            f.a_fail_unimodal,
            f.boundary.min(),
            math.degrees(f.theta_rad[int(np.argmin(f.boundary))]),
            f.fit_residual_max(),
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
