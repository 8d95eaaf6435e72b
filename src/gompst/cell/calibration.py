"""Calibration experiments of the virtual cell (issue 3, properties 1–6).

Each function runs the real cell (scene, controller, suction physics, sensor) and returns typed
results; ``stages/cell_calibration.py`` turns them into figures and ``calibration.json``, and the
tests call the quick ones. Nothing here changes the physics: the experiments only choose what
the robot does (hold, lift) or what extra load acts on the block (a pull test, as a materials
tester would apply).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gompst.cell.lift import LiftRequest, LiftRunner
from gompst.cell.params import TrialPhysics
from gompst.cell.simulate import RunRecord, Setpoints, simulate


def hold_setpoints(runner: LiftRunner, angle_deg: float) -> Setpoints:
    """Setpoints that keep the arm at the lift start pose of ``angle_deg``."""
    q0 = runner.joint_path(angle_deg)(0.0)
    z = np.zeros((2, 6))
    return Setpoints(runner.cell.command_period_s, np.stack([q0, q0]), z, z)


def static_hold(
    runner: LiftRunner,
    mass_kg: float,
    angle_deg: float,
    duration_s: float,
    physics: TrialPhysics | None = None,
    seed: int = 0,
) -> RunRecord:
    """Hold the block still at the lift start pose for ``duration_s`` (after the settle)."""
    ph = physics if physics is not None else runner.cell.nominal()
    return simulate(
        runner.scene(mass_kg),
        ph,
        hold_setpoints(runner, angle_deg),
        np.random.default_rng(seed),
        hold_after_s=duration_s,
        stop_after_failure_s=0.05,
    )


def pulse(peak_n: float, start_s: float, width_s: float, ramp_s: float) -> Callable[[float], float]:
    """Trapezoid load profile (N): ramps ``ramp_s``, plateau ``width_s`` at ``peak_n``."""

    def f(t: float) -> float:
        x = t - start_s
        if x <= 0.0 or x >= 2 * ramp_s + width_s:
            return 0.0
        if x < ramp_s:
            return peak_n * x / ramp_s
        if x <= ramp_s + width_s:
            return peak_n
        return peak_n * (2 * ramp_s + width_s - x) / ramp_s

    return f


def pull_test(
    runner: LiftRunner,
    mass_kg: float,
    angle_deg: float,
    load: Callable[[float], float],
    duration_s: float = 1.0,
    physics: TrialPhysics | None = None,
    seed: int = 0,
) -> RunRecord:
    """Static hold with an extra force ``load(t)`` (N) on the block along the suction normal
    (tool +z, pulling the block off the cups); t on the run clock (settling included)."""
    ph = physics if physics is not None else runner.cell.nominal()
    scene = runner.scene(mass_kg)
    from gompst.cell.lift import grasp_rotation

    normal = grasp_rotation(angle_deg)[:, 2]

    def force(t: float) -> np.ndarray:
        return normal * load(t)

    return simulate(
        scene,
        ph,
        hold_setpoints(runner, angle_deg),
        np.random.default_rng(seed),
        hold_after_s=duration_s,
        external_force=force,
    )


@dataclass(frozen=True)
class PressureLead:
    """When the manifold vacuum (gauge) first fell ≥ ``fraction`` below its static level after
    motion start (``t_drop_s``, s), its static level (kPa gauge: median before motion start),
    and how long before the true separation that was (``lead_s``, s; None when the lift held or
    the vacuum never fell)."""

    static_gauge_kpa: float
    t_drop_s: float | None
    t_separation_s: float | None
    lead_s: float | None


def _lead(
    t: np.ndarray,
    p: np.ndarray,
    motion_start_s: float,
    t_separation_s: float | None,
    fraction: float,
    p_atm_pa: float,
) -> PressureLead:
    """:class:`PressureLead` of one pressure trace: ``t`` (K,) s, ``p`` (K,) absolute Pa."""
    before = t < motion_start_s
    gauge = p_atm_pa - p
    static = float(np.median(gauge[before])) if np.any(before) else float(gauge[0])
    idx = np.flatnonzero((gauge < (1.0 - fraction) * static) & ~before)
    t_drop = float(t[idx[0]]) if len(idx) else None
    lead = None if (t_drop is None or t_separation_s is None) else t_separation_s - t_drop
    return PressureLead(static / 1e3, t_drop, t_separation_s, lead)


def pressure_lead(
    record: RunRecord, fraction: float = 0.10, p_atm_pa: float = 101325.0
) -> PressureLead:
    """Lead of the *sensed* drop (readings as logged, what the learner sees: 4 ms lag, one
    reading per 6 ms) over the true separation of ``record``."""
    return _lead(
        record.pressure_t,
        record.pressure_pa,
        record.motion_start_s,
        record.t_separation_s,
        fraction,
        p_atm_pa,
    )


def manifold_lead(
    record: RunRecord, fraction: float = 0.10, p_atm_pa: float = 101325.0
) -> PressureLead:
    """Lead of the drop of the *true* manifold pressure (``record.manifold_pa`` on the 1 ms
    physics clock, no sensor) over the true separation of ``record``; same definition as
    :func:`pressure_lead`."""
    return _lead(
        record.truth_t,
        record.manifold_pa,
        record.motion_start_s,
        record.t_separation_s,
        fraction,
        p_atm_pa,
    )


def failure_boundary(
    runner: LiftRunner,
    mass_kg: float,
    angle_deg: float,
    j_max: float,
    a_grid: np.ndarray,
    seed: int = 0,
) -> float | None:
    """Smallest ``a_max`` of ``a_grid`` (ascending) whose lift fails at this ``j_max`` (bisection
    on the grid, assuming failures are monotone in ``a_max``); None if none fails."""
    a_grid = np.asarray(a_grid, dtype=float)

    def fails(i: int) -> bool:
        return runner.run(LiftRequest(mass_kg, angle_deg, float(a_grid[i]), j_max, seed)).failed

    lo, hi = -1, len(a_grid) - 1
    if not fails(hi):
        return None
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if fails(mid):
            hi = mid
        else:
            lo = mid
    return float(a_grid[hi])
