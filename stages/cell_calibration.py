"""DVC stage ``cell_calibration``: evidence that the nominal virtual cell behaves as required.

Runs the cell (issue 3, properties 1–6) and writes ``results/cell/calibration.json`` and the
figures ``results/cell/{lifts,boundary,pressure_lead,history,seeds}.png``. Reads ``params.yaml``
(groups ``cell``, ``object``, ``robot``, ``gripper``). Usage::

    python stages/cell_calibration.py [--params params.yaml] [--out results/cell] [--quick]
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import hashlib
import itertools
import logging
import sys
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from gompst.cell.calibration import (
    failure_boundary,
    manifold_lead,
    pressure_lead,
    pull_test,
    pulse,
    static_hold,
)
from gompst.cell.lift import LiftRequest, LiftRunner
from gompst.config import HEADLINE, load_params
from gompst.io import atomic_path, atomic_write_json
from gompst.robot.model import load_robot_from_params

log = logging.getLogger("cell_calibration")

SLOW = (2.0, 20.0)
FASTEST = (40.0, 2000.0)
ANGLES = (0.0, 45.0, 90.0)
BOUNDARY_MASSES = (1.3, 1.5, 1.7, 2.0)
BOUNDARY_J = (50.0, 150.0, 500.0, 2000.0)
A_GRID = np.array([2, 3, 4, 5, 6, 7, 8, 10, 12, 14, 16, 18, 20, 24, 28, 32, 36, 40], dtype=float)
DPI = 90
RANDOM_HOLD_SEEDS = 8  # randomised cells (trial seeds 0..7) holding the heaviest block
RANDOM_LIFT_SEEDS = 5  # randomised cells (trial seeds 0..4) of the slow and fastest lifts
DROP_FRACTION = 0.10  # property 4: a drop of 10 % of the static vacuum level ...
LEAD_MS = 30.0  # ... must come at least this long before the separation
PERCENTILES = (5, 25, 50, 75, 95)


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    plt.close(fig)


def _ms(seconds: float | None) -> float | None:
    """Seconds to ms rounded to 0.1 ms (None stays None)."""
    return None if seconds is None else round(1e3 * seconds, 1)


def static_holds(runner: LiftRunner, masses, hold_s: float) -> dict:
    """Property 1: static holds of ``hold_s`` at 0/45/90° for every mass (nominal cell), and for
    the heaviest mass in randomised cells."""
    out = []
    for mass in masses:
        for angle in ANGLES:
            rec = static_hold(runner, mass, angle, hold_s)
            out.append(
                {
                    "mass_kg": mass,
                    "angle_deg": angle,
                    "held": not rec.failed,
                    "t_fail_s": rec.t_separation_s,
                    "max_displacement_mm": round(1e3 * float(rec.separation_m.max()), 3),
                    "end_cup_vacuum_kpa": round((101.325e3 - rec.cup_pa[-1].mean()) / 1e3, 3),
                }
            )
            log.info("static hold %.1f kg %3.0f deg: %s", mass, angle, out[-1]["held"])
    heaviest = max(masses)
    randomised = []
    for angle in ANGLES:
        for seed in range(RANDOM_HOLD_SEEDS):
            ph = runner.cell.sample_trial(np.random.default_rng(seed))
            rec = static_hold(runner, heaviest, angle, hold_s, physics=ph, seed=seed)
            randomised.append({"angle_deg": angle, "seed": seed, "held": not rec.failed})
    return {
        "hold_s": hold_s,
        "runs": out,
        "all_held": all(r["held"] for r in out),
        "randomised_heaviest": {
            "mass_kg": heaviest,
            "trials": randomised,
            "held_fraction": float(np.mean([r["held"] for r in randomised])),
        },
    }


def slow_and_fast(runner: LiftRunner, out_dir: Path) -> dict:
    """Property 2: the slow lift holds and the fastest fails, at 0° and 90°, 1.3 kg, judged on
    the nominal cell (``CellParams.nominal()``; trial seed 0 drives only its sensor noise); the
    randomised trials of seeds ``0..RANDOM_LIFT_SEEDS-1`` show the spread. Plots the nominal
    runs (``lifts.png``)."""
    nominal = runner.cell.nominal()
    seeds = list(range(RANDOM_LIFT_SEEDS))
    fig, axes = plt.subplots(2, 2, figsize=(9, 5.5), sharex=True)
    runs = {}
    for col, angle in enumerate((0.0, 90.0)):
        rows = []
        for label, (a, j) in (("slow", SLOW), ("fastest", FASTEST)):
            nom = runner.run(LiftRequest(1.3, angle, a, j, 0), keep_record=True, physics=nominal)
            rec = nom.record
            outcome = f"failed at {nom.t_fail_s:.3f} s" if nom.failed else "held"
            sf = np.linalg.norm(rec.specific_force_tool, axis=1)
            axes[0, col].plot(rec.joint_t, sf, label=f"{label} a={a:g} j={j:g}: {outcome}")
            axes[1, col].plot(rec.pressure_t, rec.pressure_pa / 1e3, label=label)
            if nom.failed:
                for ax in axes[:, col]:
                    ax.axvline(nom.t_fail_s, color="k", ls=":", lw=1)
            trials = [runner.run(LiftRequest(1.3, angle, a, j, seed)) for seed in seeds]
            rows.append(
                {
                    "label": label,
                    "a_max": a,
                    "j_max": j,
                    "nominal": {
                        "failed": nom.failed,
                        "t_fail_s": nom.t_fail_s,
                        "saturated_steps": int(nom.saturated_steps),
                        "peak_specific_force": round(nom.peak_specific_force, 2),
                    },
                    "randomised": {
                        "seeds": seeds,
                        "failed": [t.failed for t in trials],
                        "saturated_steps": [int(t.saturated_steps) for t in trials],
                    },
                }
            )
            log.info("%s lift %2.0f deg: nominal %s", label, angle, outcome)
        runs[f"{angle:g}deg"] = rows
        axes[0, col].set_title(f"1.3 kg, grasp angle {angle:g}°, nominal cell")
        axes[1, col].set_xlabel("time [s] (dotted: true separation)")
    axes[0, 0].set_ylabel("‖specific force‖ [m/s²]")
    axes[1, 0].set_ylabel("sensed manifold p [kPa abs]")
    for ax in axes[0]:
        ax.legend(fontsize=7)
    axes[1, 0].legend(fontsize=7)
    fig.tight_layout()
    _save(fig, out_dir / "lifts.png")
    rows = [r for angle_rows in runs.values() for r in angle_rows]
    nominal_ok = all(r["nominal"]["failed"] == (r["label"] == "fastest") for r in rows)
    slow = [f for r in rows if r["label"] == "slow" for f in r["randomised"]["failed"]]
    fast = [f for r in rows if r["label"] == "fastest" for f in r["randomised"]["failed"]]
    return {
        "runs": runs,
        "nominal_slow_holds_fastest_fails": nominal_ok,
        "slow_holds_fastest_fails": nominal_ok,  # the property (nominal cell); older key
        "randomised_seeds": seeds,
        "randomised_slow_held_fraction": float(np.mean(np.logical_not(slow))),
        "randomised_fastest_failed_fraction": float(np.mean(fast)),
    }


def boundary(runner: LiftRunner, out_dir: Path, masses, j_values) -> tuple[dict, list]:
    """Property 3: smallest failing a_max per (mass, angle, j_max), trial seed 0 (a drawn cell)."""
    table = []
    failing = []
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8), sharey=True)
    for col, angle in enumerate((0.0, 90.0)):
        for mass in masses:
            a_fail = []
            for j in j_values:
                a = failure_boundary(runner, mass, angle, j, A_GRID, seed=0)
                a_fail.append(a)
                table.append({"mass_kg": mass, "angle_deg": angle, "j_max": j, "a_fail": a})
                if a is not None:
                    failing.append(LiftRequest(mass, angle, a, j, 0))
                log.info("boundary %.1f kg %2.0f deg j=%g: a_fail=%s", mass, angle, j, a)
            y = [np.nan if a is None else a for a in a_fail]
            axes[col].plot(j_values, y, "o-", label=f"{mass:g} kg")
        axes[col].set_xscale("log")
        axes[col].minorticks_off()
        axes[col].set_xticks(list(j_values), [f"{j:g}" for j in j_values])
        axes[col].set_xlabel("j_max [m/s³] (missing point: no failure up to a_max = 40)")
        axes[col].set_title(f"grasp angle {angle:g}° (lowest failing a_max)")
    axes[0].set_ylabel("a_max at failure [m/s²]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    _save(fig, out_dir / "boundary.png")
    monotone = True
    for angle in (0.0, 90.0):
        for j in j_values:
            vals = [r["a_fail"] for r in table if r["angle_deg"] == angle and r["j_max"] == j]
            vals = [np.inf if v is None else v for v in vals]  # masses ascending
            monotone &= all(b <= a for a, b in itertools.pairwise(vals))
    return {"a_grid": A_GRID.tolist(), "table": table, "monotone_in_mass": bool(monotone)}, failing


def _lead_stats(values_ms: list[float | None]) -> dict:
    """Summary of leads (ms; None: no drop seen): n with a drop, min, median, percentiles
    5/25/50/75/95, fraction ≥ ``LEAD_MS``."""
    v = np.array([x for x in values_ms if x is not None], dtype=float)
    if not len(v):
        return {"n": 0, "all_have_a_drop": False}
    return {
        "n": len(v),
        "all_have_a_drop": bool(len(v) == len(values_ms)),
        "min_ms": float(v.min()),
        "median_ms": float(np.median(v)),
        "percentiles_ms": {str(q): round(float(np.percentile(v, q)), 2) for q in PERCENTILES},
        "fraction_at_least_30ms": float(np.mean(v >= LEAD_MS)),
    }


def leads(runner: LiftRunner, out_dir: Path, requests: list[LiftRequest]) -> dict:
    """Property 4: the 10 % manifold vacuum drop precedes the true separation (grasp lost: no
    cup holding) by ≥ 30 ms, at the boundary lifts ``requests``. Judged on the true manifold
    pressure (1 ms physics clock); the lead of the sensed readings (what the learner sees) is
    reported beside it. ``drop_after_separation_ms``: the 10 mm drop confirmation after it."""
    rows = []
    for req in requests:
        rec = runner.run(req, keep_record=True).record
        true_lead = manifold_lead(rec, DROP_FRACTION)
        sensed_lead = pressure_lead(rec, DROP_FRACTION)
        rows.append(
            {
                "mass_kg": req.mass_kg,
                "angle_deg": req.grasp_angle_deg,
                "a_max": req.a_max,
                "j_max": req.j_max,
                "manifold_lead_ms": _ms(true_lead.lead_s),
                "sensed_lead_ms": _ms(sensed_lead.lead_s),
                "drop_after_separation_ms": _ms(rec.t_drop_s - rec.t_separation_s),
            }
        )
    true_ms = [r["manifold_lead_ms"] for r in rows]
    sensed_ms = [r["sensed_lead_ms"] for r in rows]
    manifold, sensed = _lead_stats(true_ms), _lead_stats(sensed_ms)
    # what the sensor costs: true lead minus sensed lead, per run with both
    cost = [round(t - s, 1) for t, s in zip(true_ms, sensed_ms, strict=True) if None not in (t, s)]
    lag_ms = 1e3 * runner.cell.sensor_lag_s
    period_ms = 1e3 / runner.cell.sensor_rate_hz

    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    masses = sorted({r["mass_kg"] for r in rows})
    mid = (2 * len(masses) - 1) / 2
    for k, (angle, marker, color) in enumerate(((0.0, "o", "C0"), (90.0, "s", "C1"))):
        sel = [r for r in rows if r["angle_deg"] == angle]
        # spread the (angle, mass) runs of one j_max sideways (log axis) so they do not overlap
        slot = [k * len(masses) + masses.index(r["mass_kg"]) - mid for r in sel]
        x = [r["j_max"] * 1.05**i for r, i in zip(sel, slot, strict=True)]
        for xi, r in zip(x, sel, strict=True):
            if None not in (r["manifold_lead_ms"], r["sensed_lead_ms"]):
                ax.plot([xi, xi], [r["manifold_lead_ms"], r["sensed_lead_ms"]], c=color, lw=0.8)
        true_y = [np.nan if r["manifold_lead_ms"] is None else r["manifold_lead_ms"] for r in sel]
        sensed_y = [np.nan if r["sensed_lead_ms"] is None else r["sensed_lead_ms"] for r in sel]
        ax.scatter(x, true_y, marker=marker, color=color, label=f"{angle:g}°, true manifold")
        ax.scatter(
            x,
            sensed_y,
            marker=marker,
            facecolors="none",
            edgecolors=color,
            label=f"{angle:g}°, sensed",
        )
    ax.axhline(LEAD_MS, color="k", ls=":", lw=1)
    ax.set_xscale("log")
    ax.minorticks_off()
    js = sorted({r["j_max"] for r in rows})
    ax.set_xticks(js, [f"{j:g}" for j in js])
    ax.set_xlabel("j_max of the boundary lift [m/s³] (0° then 90°, each light to heavy)")
    ax.set_ylabel("10 % drop to separation lead [ms]")
    ax.set_title("Manifold vacuum drop before separation (dotted: 30 ms)", fontsize=10)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    _save(fig, out_dir / "pressure_lead.png")
    return {
        "runs": rows,
        "drop_fraction": DROP_FRACTION,
        "threshold_ms": LEAD_MS,
        "manifold": manifold,
        "sensed": sensed,
        "manifold_lead_at_least_30ms_all": bool(
            rows and manifold["all_have_a_drop"] and manifold["min_ms"] >= LEAD_MS
        ),
        "sensed_lead_at_least_30ms_all": bool(
            rows and sensed["all_have_a_drop"] and sensed["min_ms"] >= LEAD_MS
        ),
        "manifold_minus_sensed_lead_ms": (
            {"min": min(cost), "median": float(np.median(cost)), "max": max(cost)} if cost else None
        ),
        "sensed_note": (
            f"the sensed readings see the drop later than the manifold: first-order lag "
            f"{lag_ms:g} ms, one reading per {period_ms:.1f} ms (the crossing shows at the next "
            f"reading) and noise; manifold_minus_sensed_lead_ms is what that costs here"
        ),
    }


def history(runner: LiftRunner, out_dir: Path, peak: float) -> dict:
    """Property 5: a short pull of the same ``peak`` (N) is survived; a sustained one fails."""
    mass, angle, ramp = 1.3, 0.0, 0.02
    runs = {}
    fig, axes = plt.subplots(3, 1, figsize=(6.5, 6), sharex=True)
    for label, width in (("short", 0.02), ("sustained", 0.4)):
        load = pulse(peak, 0.35, width, ramp)
        rec = pull_test(runner, mass, angle, load, duration_s=0.9)
        runs[label] = {
            "plateau_s": width,
            "ramp_s": ramp,
            "peak_n": peak,
            "failed": rec.failed,
            "t_fail_s": rec.t_separation_s,
            "min_manifold_vacuum_kpa": round((101.325e3 - rec.manifold_pa.max()) / 1e3, 3),
        }
        t = rec.truth_t
        axes[0].plot(t, [load(x) for x in t], label=f"{label} ({2 * ramp + width:.2f} s)")
        axes[1].plot(t, (101.325e3 - rec.manifold_pa) / 1e3, label=label)
        axes[2].plot(t, 1e3 * rec.separation_m, label=label)
    axes[0].set_ylabel("extra pull [N]")
    axes[1].set_ylabel("manifold vacuum [kPa]")
    axes[2].set_ylabel("block displacement [mm]")
    axes[2].set_xlabel("time [s]")
    axes[2].set_ylim(0, 15)
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"1.3 kg, top-down: pull of the same peak ({peak:g} N), short vs sustained")
    fig.tight_layout()
    _save(fig, out_dir / "history.png")
    return {"runs": runs, "short_survived_sustained_failed": (not runs["short"]["failed"])
            and runs["sustained"]["failed"]}  # fmt: skip


def seeds(runner: LiftRunner, out_dir: Path, n: int) -> dict:
    """Property 6: identical logs for one seed; different seeds differ, within the ranges."""
    req = LiftRequest(1.5, 45.0, 8.0, 150.0, seed=11)
    digests = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(2):
            d = runner.run(req, Path(tmp) / str(k)).log_dir
            h = hashlib.sha256()
            for name in ("meta.json", "joints.csv", "pressure.csv", "truth.json", "truth.npz"):
                h.update((d / name).read_bytes())
            digests.append(h.hexdigest())
    vac, mu = [], []
    for seed in range(n):
        ph = runner.cell.sample_trial(np.random.default_rng(seed))
        vac.append(ph.ejector_vacuum_pa / 1e3)
        mu.append(ph.friction_mu)
    statics = []
    for seed in range(min(n, 12)):
        rec = static_hold(
            runner, 1.5, 0.0, 0.05, runner.cell.sample_trial(np.random.default_rng(seed))
        )
        statics.append((101.325e3 - float(rec.manifold_pa[-1])) / 1e3)
    fig, axes = plt.subplots(1, 3, figsize=(9, 2.8))
    axes[0].hist(vac, bins=12)
    axes[0].set_xlabel("ejector vacuum [kPa]")
    axes[1].hist(mu, bins=12)
    axes[1].set_xlabel("lip friction μ")
    axes[2].hist(statics, bins=8)
    axes[2].set_xlabel("static manifold vacuum [kPa]")
    fig.tight_layout()
    _save(fig, out_dir / "seeds.png")
    r_v, r_m = runner.cell.ejector_vacuum_kpa, runner.cell.friction_mu
    return {
        "same_seed_identical": digests[0] == digests[1],
        "digest": digests[0],
        "vacuum_kpa_range": [min(vac), max(vac)],
        "friction_range": [min(mu), max(mu)],
        "within_ranges": bool(
            r_v.low <= min(vac)
            and max(vac) <= r_v.high
            and r_m.low <= min(mu)
            and max(mu) <= r_m.high
        ),
        "static_manifold_vacuum_kpa": [round(v, 3) for v in statics],
        "seeds_differ": len({round(v, 6) for v in statics}) == len(statics),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    parser.add_argument(
        "--regime", default=HEADLINE, help="regime of experiment.regimes (default: headline)"
    )
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--quick", action="store_true", help="short holds, coarse boundary")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    params = load_params(args.params, regime=args.regime)
    out_dir = args.out or Path(params.paths.results) / "cell"
    out_dir.mkdir(parents=True, exist_ok=True)
    robot = load_robot_from_params(params)
    runner = LiftRunner.from_params(robot, params)
    t0 = time.perf_counter()
    masses = [float(m) for m in params.object.all_masses_kg]
    report = {
        "command": "python stages/cell_calibration.py" + (" --quick" if args.quick else ""),
        "property_1_static_hold": static_holds(runner, masses, 1.0 if args.quick else 10.0),
        "property_2_slow_vs_fastest": slow_and_fast(runner, out_dir),
    }
    b_masses = BOUNDARY_MASSES[::3] if args.quick else BOUNDARY_MASSES
    b_j = BOUNDARY_J[::3] if args.quick else BOUNDARY_J
    report["property_3_boundary"], failing = boundary(runner, out_dir, b_masses, b_j)
    report["property_4_pressure_lead"] = leads(runner, out_dir, failing)
    report["property_5_history"] = history(
        runner, out_dir, float(params.cell.calibration.history_pull_n)
    )
    report["property_6_seeds"] = seeds(runner, out_dir, 200)
    report["wall_time_s"] = round(time.perf_counter() - t0, 1)
    atomic_write_json(out_dir / "calibration.json", report)
    log.info("wrote %s in %.0f s", out_dir / "calibration.json", report["wall_time_s"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
