"""Boundary search: walk logic against deterministic oracles, seeds, fan-out, outputs."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from datasynth import DETECTOR, make_log, oracle_lift, oracle_threshold

from gompst.data.collect import (
    CollectConfig,
    boundary_walk,
    collect_and_record,
    judge_log,
    lift_seed,
    plot_grid,
)
from gompst.data.rawlog import LogFormatError, read_raw_log


def _monotone_boundary(rng, n_a, n_j):
    """k_star[i]: smallest failing j index at a index i (n_j = never fails), non-increasing."""
    k = np.sort(rng.integers(0, n_j + 1, size=n_a))[::-1]
    return k


@pytest.mark.parametrize("seed", range(40))
def test_walk_straddles_a_random_monotone_boundary(seed):
    rng = np.random.default_rng(seed)
    n_a, n_j = int(rng.integers(2, 12)), int(rng.integers(2, 12))
    k_star = _monotone_boundary(rng, n_a, n_j)
    steps = boundary_walk(n_a, n_j, lambda i, k, _: bool(k >= k_star[i]))
    assert 1 <= len(steps) <= n_a + 2 * n_j - 2
    assert [s.step for s in steps] == list(range(len(steps)))
    for s in steps:  # the oracle's outcome is what the walk recorded
        assert s.failed == (s.j_idx >= k_star[s.a_idx])
    # moves: one grid step at a time, j up only while ascending, a never decreases
    for a, b in itertools.pairwise(steps):
        di, dk = b.a_idx - a.a_idx, b.j_idx - a.j_idx
        assert (di, dk) in {(0, 1), (1, 0), (0, -1)}
        if a.failed:
            assert (di, dk) == (0, -1)
        if dk == 1:
            assert a.phase == "ascend"
            assert not a.failed
    # ascend starts at the lowest a_max and the lowest j_max
    assert (steps[0].a_idx, steps[0].j_idx) == (0, 0)
    trace = [s for s in steps if s.phase == "trace"]
    # in the trace phase every hold sits just below the boundary, and in every column with a
    # failure the lowest failure sits on it: the lifts straddle the boundary
    for s in trace:
        if not s.failed:
            assert s.j_idx == k_star[s.a_idx] - 1
    for i in {s.a_idx for s in steps if s.failed}:
        lowest = min(s.j_idx for s in steps if s.failed and s.a_idx == i)
        assert lowest == k_star[i]
    # the walk ends for a reason: a ran out, or a failure at the lowest jerk, or all held
    last = steps[-1]
    ran_out = last.a_idx == n_a - 1 and not last.failed
    assert ran_out or (last.failed and last.j_idx == 0)


def test_walk_edge_cases():
    held = boundary_walk(4, 5, lambda i, k, _: False)
    assert len(held) == 4 + 5 - 1
    assert [(s.a_idx, s.j_idx) for s in held[:5]] == [(0, k) for k in range(5)]
    assert all(s.j_idx == 4 for s in held[4:])
    assert len(boundary_walk(4, 5, lambda i, k, _: True)) == 1
    assert len(boundary_walk(10, 10, lambda i, k, _: i + k > 6, max_lifts=5)) == 5
    calls = []
    out = boundary_walk(5, 5, lambda i, k, n: calls.append(n) or (None if n == 2 else False))
    assert len(out) == 2
    assert calls == [0, 1, 2]
    with pytest.raises(ValueError, match="at least one level"):
        boundary_walk(0, 3, lambda i, k, _: False)


def test_lift_seeds_are_distinct_and_stable():
    seeds = {
        lift_seed(7, m, a, p, s)
        for m in range(4)
        for a in range(5)
        for p in range(5)
        for s in range(31)
    }
    assert len(seeds) == 4 * 5 * 5 * 31
    assert lift_seed(7, 1, 2, 3, 4) == lift_seed(7, 1, 2, 3, 4)
    assert lift_seed(7, 1, 2, 3, 4) != lift_seed(8, 1, 2, 3, 4)


def _cfg(workers=1, passes=2):
    return CollectConfig(
        masses_kg=(1.3, 2.0),
        grasp_angles_deg=(0.0, 90.0),
        a_max_range=(2.0, 40.0),
        j_max_range=(20.0, 2000.0),
        n_a=5,
        n_j=5,
        spacing="log",
        passes=passes,
        max_lifts_per_walk=None,
        workers=workers,
        seed=11,
    )


def test_collect_with_oracle_cell(tmp_path: Path):
    cfg = _cfg()
    lifts, grid, summary = collect_and_record(cfg, tmp_path / "raw", oracle_lift, False)
    assert summary["walks"] == 2 * 2 * 2
    assert summary["lifts"] == len(lifts)
    assert summary["pressure_vs_truth_agreement"] == 1.0
    assert 0 < summary["failed"] < summary["lifts"]
    # one raw-log folder per lift, named by its lift id, readable
    folders = sorted(p.name for p in (tmp_path / "raw").iterdir())
    assert folders == sorted(lifts["lift_id"])
    log = read_raw_log(tmp_path / "raw" / lifts["lift_id"].iloc[3])
    row = lifts.iloc[3]
    assert log.meta.a_max == pytest.approx(row["a_max"])
    assert log.meta.mass_kg == row["mass_kg"]
    # outcomes follow the oracle (decided from pressure)
    expect = lifts["a_max"] * np.sqrt(lifts["j_max"]) > [
        oracle_threshold(m, a)
        for m, a in zip(lifts["mass_kg"], lifts["grasp_angle_deg"], strict=True)
    ]
    assert (lifts["failed"] == expect).all()
    # passes are shifted: pass 1 levels lie between pass 0 levels
    a0 = np.unique(lifts.loc[lifts["pass_index"] == 0, "a_max"])
    a1 = np.unique(lifts.loc[lifts["pass_index"] == 1, "a_max"])
    assert not set(np.round(a0, 9)) & set(np.round(a1, 9))
    # the grid table
    assert grid["lifts"].sum() == len(lifts)
    assert set(grid["outcome"]) <= {"held", "failed", "mixed"}
    png = tmp_path / "grid.png"
    plot_grid(lifts, cfg, png)
    assert png.stat().st_size < 300_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_collect_is_independent_of_workers(tmp_path: Path):
    one, _, _ = collect_and_record(_cfg(1, 1), tmp_path / "a", oracle_lift, False)
    two, _, _ = collect_and_record(_cfg(2, 1), tmp_path / "b", oracle_lift, False)
    cols = [c for c in one.columns if c != "wall_s"]
    pd.testing.assert_frame_equal(one[cols], two[cols])
    name = one["lift_id"].iloc[0]
    assert (tmp_path / "a" / name / "pressure.csv").read_bytes() == (
        tmp_path / "b" / name / "pressure.csv"
    ).read_bytes()


def test_failure_comes_from_pressure_not_truth(tmp_path: Path):
    d = make_log(tmp_path, "lift_x", seed=1, t_fail=None)

    class Claim:  # the cell's truth claims a failure; the logged pressure shows a hold
        failed = True
        t_fail_s = 0.5
        peak_specific_force = 12.0

    out = judge_log(d, DETECTOR, Claim(), read_raw_log, LogFormatError)
    assert out.failed is False
    assert out.status == "held"
    assert out.truth_failed is True
    assert out.truth_t_fail_s == pytest.approx(0.5)
    (d / "pressure.csv").unlink()
    bad = judge_log(d, DETECTOR, Claim(), read_raw_log, LogFormatError)
    assert bad.status == "invalid_log"
    assert math.isnan(bad.t_loss_s)


def test_config_validation():
    with pytest.raises(ValueError, match="grasp_angles_deg"):
        CollectConfig((1.3,), (120.0,), (2.0, 40.0), (20.0, 2000.0), 5, 5, "log", 1, None, 1, 0)
    with pytest.raises(ValueError, match="lo < hi"):
        CollectConfig((1.3,), (0.0,), (40.0, 2.0), (20.0, 2000.0), 5, 5, "log", 1, None, 1, 0)


@pytest.mark.parametrize("experiment", ["paper", "tiny"])
def test_configs_compose_into_valid_settings(experiment):
    from omegaconf import OmegaConf

    from gompst.config import compose_params, settings
    from gompst.data.ingest import IngestConfig
    from gompst.data.label import LabelSettings

    cfg = OmegaConf.create(compose_params([f"experiment={experiment}"]))
    collect = settings(cfg, "collect", CollectConfig)
    settings(cfg, "ingest", IngestConfig, robot_name=cfg.robot.name)
    settings(cfg, "label", LabelSettings)
    assert set(collect.masses_kg) <= set(cfg.object.train_masses_kg)
    walks = len(collect.masses_kg) * len(collect.grasp_angles_deg) * collect.passes
    bound = walks * (collect.n_a + 2 * collect.n_j - 2)
    if experiment == "tiny":
        assert bound <= 100  # a few dozen lifts for CI
    else:
        assert collect.masses_kg == (1.3, 1.5, 1.7, 2.0)
        assert bound >= 2400  # room for the paper's ~2,400 lifts
