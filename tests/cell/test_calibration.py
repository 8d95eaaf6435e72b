"""Issue 3 calibration properties that are quick to check (the rest are `slow`)."""

from __future__ import annotations

import itertools
from types import SimpleNamespace

import numpy as np
import pytest

from gompst.cell.calibration import (
    failure_boundary,
    manifold_lead,
    pressure_lead,
    pull_test,
    pulse,
    static_hold,
)
from gompst.cell.lift import LiftRequest


def test_history_short_pulse_survived_sustained_fails(regime_runner, regime_params):
    """Property 5, in every regime: the same peak pull (the regime's
    ``calibration.history_pull_n``), 60 ms long vs 440 ms long, 1.3 kg top-down."""
    peak = float(regime_params.cell.calibration.history_pull_n)
    runner = regime_runner
    short = pull_test(runner, 1.3, 0.0, pulse(peak, 0.35, 0.02, 0.02), duration_s=0.6)
    sustained = pull_test(runner, 1.3, 0.0, pulse(peak, 0.35, 0.40, 0.02), duration_s=0.6)
    assert not short.failed
    assert sustained.failed
    # the short pulse did load the seal: vacuum dipped (by > 1 %, 20x the sensor noise), then
    # recovered; the paper cell's soft lip leaks little until it lets go (2.5 % here, 18 % strong)
    static = 101325.0 - short.manifold_pa[0]
    dip = 101325.0 - short.manifold_pa.max()
    assert dip < 0.99 * static
    assert 101325.0 - short.manifold_pa[-1] == pytest.approx(static, rel=0.02)


@pytest.mark.parametrize(("mass", "angle", "j_max"), [(2.0, 0.0, 2000.0), (1.7, 0.0, 500.0)])
def test_pressure_drops_well_before_separation_at_the_boundary(strong_runner, mass, angle, j_max):
    """Property 4 for peel failures at the boundary (strong cell): the true manifold vacuum falls
    ≥ 10 % at least 30 ms before the grasp is lost; the sensed readings show it at least 30 ms
    less one sensor period before (the sensed drop time is a sample time, behind a 4 ms lag).
    The paper cell's soft lip lets go later: see the next test."""
    runner = strong_runner
    grid = np.array([3, 4, 5, 6, 8, 10, 12, 15, 18, 22, 26, 30, 35, 40], dtype=float)
    a_fail = failure_boundary(runner, mass, angle, j_max, grid, seed=0)
    assert a_fail is not None
    res = runner.run(LiftRequest(mass, angle, a_fail, j_max, 0), keep_record=True)
    true_lead = manifold_lead(res.record)
    assert true_lead.lead_s is not None
    assert true_lead.lead_s >= 0.030
    sensed = pressure_lead(res.record)
    assert sensed.lead_s is not None
    assert sensed.lead_s >= 0.030 - 1.0 / runner.cell.sensor_rate_hz
    assert sensed.t_drop_s > true_lead.t_drop_s  # the sensor can only see it later


@pytest.mark.parametrize(("mass", "j_max"), [(2.0, 2000.0), (1.7, 500.0), (1.3, 150.0)])
def test_paper_cell_pressure_drops_before_top_down_separation(paper_runner, mass, j_max):
    """Property 4 in the paper cell, the form it keeps (results/cell/README.md, R4): at the
    top-down boundary the true manifold vacuum falls 10 % before the grasp is lost (a lead
    shorter than the strong cell's 30 ms: its lip seals until it is almost unloaded), and the
    sensed readings show the drop no later than one sensor period after the separation."""
    runner = paper_runner
    grid = np.array([3, 4, 5, 6, 8, 10, 12, 15, 18, 22, 26, 30, 35, 40], dtype=float)
    a_fail = failure_boundary(runner, mass, 0.0, j_max, grid, seed=0)
    assert a_fail is not None
    res = runner.run(LiftRequest(mass, 0.0, a_fail, j_max, 0), keep_record=True)
    true_lead = manifold_lead(res.record)
    assert true_lead.lead_s is not None
    assert true_lead.lead_s > 0.0
    sensed = pressure_lead(res.record)
    assert sensed.lead_s is not None
    assert sensed.lead_s > -1.0 / runner.cell.sensor_rate_hz


def _ramp_record(t_separation_s: float | None) -> SimpleNamespace:
    """A RunRecord-like trace on a 1 ms clock: 30 kPa gauge static until motion start (0.25 s)
    but for one dip to 10 kPa at 10 ms (ignored by the median and, being before motion start,
    by the drop search), then from 0.3005 s the vacuum falls at 100 kPa/s: it crosses 27 kPa
    (10 % down) at 0.3305 s, first sample below 0.331 s. Sensed: every 6th sample (6 ms)."""
    p_atm = 101325.0
    t = np.arange(0.0, 0.5, 0.001)
    gauge = np.where(t > 0.3005, 30e3 - 100e3 * (t - 0.3005), 30e3)
    gauge[10] = 10e3
    p = p_atm - gauge
    return SimpleNamespace(
        truth_t=t,
        manifold_pa=p,
        pressure_t=t[::6],
        pressure_pa=p[::6],
        motion_start_s=0.25,
        t_separation_s=t_separation_s,
    )


def test_manifold_lead_of_a_known_ramp():
    rec = _ramp_record(t_separation_s=0.371)
    lead = manifold_lead(rec)
    assert lead.static_gauge_kpa == pytest.approx(30.0)
    assert lead.t_drop_s == pytest.approx(0.331)
    assert lead.t_separation_s == 0.371
    assert lead.lead_s == pytest.approx(0.040)
    # same definition on the sensor's clock: the first reading below is at 0.336 s
    assert pressure_lead(rec).t_drop_s == pytest.approx(0.336)
    assert pressure_lead(rec).lead_s == pytest.approx(0.035)
    # a larger fraction is crossed later: 20 % (24 kPa) at 0.3605 s, first sample 0.361 s
    assert manifold_lead(rec, fraction=0.20).t_drop_s == pytest.approx(0.361)
    held = manifold_lead(_ramp_record(t_separation_s=None))
    assert held.t_drop_s == pytest.approx(0.331)
    assert held.lead_s is None


def test_pressure_drop_precedes_every_separation(strong_runner):
    """Property 4, weaker form, for any failing lift of the strong cell: the sensor sees the drop
    first. (In the paper cell a side-grasped block can slide 10 mm off with its seals intact.)"""
    runner = strong_runner
    n_failed = 0
    for k, (mass, angle, a, j) in enumerate(
        [(1.3, 90.0, 40.0, 2000.0), (2.0, 90.0, 10.0, 150.0), (1.5, 45.0, 30.0, 1000.0)]
    ):
        res = runner.run(LiftRequest(mass, angle, a, j, seed=k), keep_record=True)
        if res.failed:
            n_failed += 1
            lead = pressure_lead(res.record)
            assert lead.lead_s is not None
            assert lead.lead_s > 0.005
    assert n_failed >= 2


@pytest.mark.slow
@pytest.mark.parametrize("mass", [1.3, 1.5, 1.6, 1.7, 2.0, 2.2])
def test_static_hold_lasts_10_s_at_every_angle(strong_runner, mass):
    """Property 1 (nominal strong cell; the paper cell holds top-down only: R1 of cell_targets)."""
    runner = strong_runner
    for angle in (0.0, 45.0, 90.0):
        rec = static_hold(runner, mass, angle, 10.0)
        assert not rec.failed, (mass, angle)
        assert rec.separation_m.max() < 2e-3


@pytest.mark.slow
@pytest.mark.parametrize("angle", [0.0, 90.0])
def test_failure_boundary_moves_with_mass(runner, angle):
    """Property 3: the lowest failing a_max does not rise with mass (heavier fails sooner)."""
    grid = np.array([2, 3, 4, 5, 6, 8, 10, 12, 15, 18, 22, 26, 30, 35, 40], dtype=float)
    for j_max in (150.0, 500.0, 2000.0):
        bounds = []
        for mass in (1.3, 1.5, 1.7, 2.0):
            a = failure_boundary(runner, mass, angle, j_max, grid, seed=0)
            bounds.append(np.inf if a is None else a)
        assert all(b <= a for a, b in itertools.pairwise(bounds)), (j_max, bounds)
        assert bounds[-1] < bounds[0] or bounds[0] == np.inf, (j_max, bounds)
