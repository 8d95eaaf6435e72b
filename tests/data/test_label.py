"""Labeling: loss detection on noisy traces, windows, split by trajectory, augmentation."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pandas as pd
import pytest
from datasynth import DETECTOR, INGEST, P_ATM_KPA, make_log
from scipy import stats

from gompst.config import load_params
from gompst.data import augment as augment_module
from gompst.data.augment import AugmentConfig, augment
from gompst.data.ingest import ingest_directories
from gompst.data.label import (
    LabelSettings,
    StaticVacuum,
    detection_accuracy,
    label_dataset,
    lift_windows,
    split_lifts,
    summary_counts,
    window_columns,
    windows_frame,
)
from gompst.robot.model import load_robot_from_params

PERIOD = 0.006
DET = DETECTOR


def _trace(rng, t_fail, leak=None):
    """Sensor-like trace: random hold level, noise, lag; optional failure and transient leak.

    Returns (t, p, t_cross): ``t_cross`` is when the noise-free trace completes the detector's
    ``onset_fraction`` of its rise (nan for a held lift)."""
    t = -0.3 + rng.uniform(0, PERIOD) + PERIOD * np.arange(int(1.8 / PERIOD))
    hold = rng.uniform(65.0, 85.0)
    p = np.full_like(t, hold)
    if leak is not None:  # a transient leak that recovers: partial rise, then back to hold
        t0, depth, width = leak
        bump = depth * (P_ATM_KPA - hold) * np.exp(-0.5 * ((t - t0) / width) ** 2)
        p += bump
    t_cross = np.nan
    if t_fail is not None:
        tau = rng.uniform(0.002, 0.012)  # venting time constant of the open cups
        p_end = P_ATM_KPA - rng.uniform(0.0, 3.0)  # the ejector keeps pulling a little
        after = t >= t_fail
        p[after] = p_end + (hold - p_end) * np.exp(-(t[after] - t_fail) / tau)
        t_cross = t_fail + tau * np.log(1.0 / (1.0 - DET.onset_fraction))
    noise = rng.uniform(0.03, 0.3)
    p = p + rng.normal(0, noise, t.size)
    spikes = rng.random(t.size) < 0.01  # rare single-sample glitches of the sensor
    p[spikes] += rng.choice([-1, 1], spikes.sum()) * rng.uniform(2, 8, spikes.sum())
    return t, np.round(p, 2), t_cross


def test_detects_failures_within_two_sampling_periods():
    """The loss time is where the rise completes ``onset_fraction``, within 2 sensor periods."""
    rng = np.random.default_rng(1234)
    errors = []
    for _ in range(300):
        t_fail = rng.uniform(0.1, 1.2)
        t, p, t_cross = _trace(rng, t_fail)
        d = DET.detect(t, p)
        assert d.failed
        errors.append(d.t_loss_s - t_cross)
        assert d.t_loss_s > t_fail - PERIOD  # never before the rise starts
    errors = np.array(errors)
    assert np.mean(np.abs(errors) <= 2 * PERIOD) >= 0.95


@pytest.mark.parametrize("seed", range(40))
def test_loss_time_is_the_interpolated_crossing_of_a_noise_free_vent(seed):
    """Closed form: a noise-free vent from ``hold`` (at t0) to ``p_end`` (reached at t1), with
    the ease-out shape λ(u) = 1 − (1 − u)³, crosses ``onset_fraction`` between the two samples
    that bracket it; the detector's loss time is the linear interpolation between exactly those
    two samples. A monotone trace is unchanged by the running median, so this holds to rounding on
    any sample grid, and an onset or bracket shifted by one sample misses it (the vent is curved,
    so interpolating from the wrong pair gives another time)."""
    rng = np.random.default_rng([71, seed])
    period = rng.uniform(0.001, 0.008)
    t = -0.3 + rng.uniform(0, period) + period * np.arange(int(1.8 / period))
    hold, p_end = rng.uniform(60.0, 85.0), P_ATM_KPA - rng.uniform(0.0, 3.0)
    t0 = rng.uniform(0.05, 1.0)
    t1 = t0 + period * rng.uniform(8.0, 40.0)
    lam = 1.0 - (1.0 - np.clip((t - t0) / (t1 - t0), 0.0, 1.0)) ** 3
    p = hold + (p_end - hold) * lam
    level = DET.onset_fraction
    i = int(np.flatnonzero(lam < level)[-1])  # lam[i] < level <= lam[i + 1]
    expected = t[i] + (level - lam[i]) / (lam[i + 1] - lam[i]) * (t[i + 1] - t[i])
    d = DET.detect(t, p)
    assert d.failed
    assert d.t_loss_s == pytest.approx(expected, abs=1e-9)
    # and the interpolation error against the continuous crossing is below one period
    u_cross = 1.0 - (1.0 - level) ** (1.0 / 3.0)
    assert abs(d.t_loss_s - (t0 + u_cross * (t1 - t0))) < period
    assert d.p_hold_kpa == pytest.approx(hold)
    assert d.p_end_kpa == pytest.approx(p_end)


def test_never_labels_a_held_lift_failed():
    rng = np.random.default_rng(99)
    for i in range(300):
        leak = None
        if i % 2:  # half of them with a deep transient leak (up to 90 % vacuum lost)
            leak = (rng.uniform(0.1, 1.0), rng.uniform(0.1, 0.9), rng.uniform(0.005, 0.05))
        t, p, _ = _trace(rng, None, leak)
        d = DET.detect(t, p)
        assert d.status == "held", (i, leak)
        assert np.isnan(d.t_loss_s)


def test_no_grasp_and_validation():
    t = np.arange(-0.2, 1.0, PERIOD)
    assert DET.detect(t, np.full_like(t, 99.0)).status == "no_grasp"
    with pytest.raises(ValueError, match="onset_fraction"):
        dataclasses.replace(DET, onset_fraction=1.2)
    with pytest.raises(ValueError, match="1-D"):
        DET.detect(t[:2], np.ones(2))


def test_windows_labels_and_padding():
    t = np.arange(-0.1, 1.0, 0.008)
    s = np.column_stack([np.sin(t), np.cos(t), t])
    x, y, t_end = lift_windows(t, s, h=6, t_step_s=0.024, t_loss_s=0.5)
    k = int(np.floor(0.5 / 0.024))
    assert x.shape == (k + 1, 6, 3)
    assert y.tolist() == [0] * k + [1]
    np.testing.assert_allclose(t_end, 0.024 * np.arange(k + 1))
    assert t_end[-1] <= 0.5 < t_end[-1] + 0.024
    # newest sample is s(t_end), oldest s(t_end - 5 t_step), before t = 0 padded with s(0)
    s0 = np.array([np.interp(0.0, t, s[:, a]) for a in range(3)])
    np.testing.assert_allclose(x[0], np.tile(s0, (6, 1)), atol=1e-12)
    np.testing.assert_allclose(x[2, :4], np.tile(s0, (4, 1)), atol=1e-12)
    j = 10
    for i in range(6):
        te = t_end[j] - (5 - i) * 0.024
        np.testing.assert_allclose(x[j, i], [np.interp(te, t, s[:, a]) for a in range(3)])
    # held lift: windows to the end of the log, all label 0
    x, y, t_end = lift_windows(t, s, h=1, t_step_s=0.024, t_loss_s=None)
    assert y.sum() == 0
    assert t_end[-1] <= t[-1] < t_end[-1] + 0.024
    # failure before the motion start: no windows
    assert lift_windows(t, s, 6, 0.024, -0.05)[1].size == 0


def test_split_is_by_trajectory_and_seeded():
    rng = np.random.default_rng(0)
    lifts = pd.DataFrame(
        {
            "lift_id": [f"l{i:03d}" for i in range(200)],
            "mass_kg": rng.choice([1.3, 1.5, 1.7, 2.0], 200),
            "failed": rng.random(200) < 0.3,
        }
    )
    a = split_lifts(lifts, 0.8, np.random.default_rng(7))
    b = split_lifts(lifts.sample(frac=1.0, random_state=3), 0.8, np.random.default_rng(7))
    assert a == b  # independent of row order
    assert set(a) == set(lifts["lift_id"])
    frac = np.mean([v == "train" for v in a.values()])
    assert 0.75 <= frac <= 0.85
    for (_, _), g in lifts.groupby(["mass_kg", "failed"]):
        splits = {a[i] for i in g["lift_id"]}
        assert splits == {"train", "test"}
    assert split_lifts(lifts, 0.8, np.random.default_rng(8)) != a


def test_augmentation_counts_and_scales():
    h = 6
    rng = np.random.default_rng(5)
    cols = window_columns(h)
    df = pd.DataFrame(rng.normal(size=(50, 3 * h)), columns=cols)
    df["label"] = (np.arange(50) % 10 == 0).astype(np.int8)
    df["lift_id"] = [f"l{i // 10}" for i in range(50)]
    cfg = AugmentConfig(epsilon=0.05, augment_failure=30, augment_success=4, symmetry="none")
    out = augment(df, h, cfg, np.random.default_rng(1))
    n1, n0 = int(df["label"].sum()), int((df["label"] == 0).sum())
    assert (out["label"] == 1).sum() == 30 * n1
    assert (out["label"] == 0).sum() == 4 * n0
    assert (~out["augmented"]).sum() == len(df)
    pd.testing.assert_frame_equal(
        out[~out["augmented"]].drop(columns="augmented").reset_index(drop=True), df
    )
    for label, lo, hi in ((1, 1.0, 1.05), (0, 0.95, 1.0)):
        orig = df[df["label"] == label]
        copies = out[out["augmented"] & (out["label"] == label)]
        reps = len(copies) // len(orig)
        ratio = copies[cols].to_numpy() / np.tile(orig[cols].to_numpy(), (reps, 1))
        # one epsilon per copy: the ratio is constant across the window's columns
        np.testing.assert_allclose(ratio, ratio[:, :1] * np.ones_like(ratio), rtol=1e-12)
        assert lo <= ratio.min()
        assert ratio.max() <= hi
        assert np.unique(np.round(ratio[:, 0], 12)).size == len(copies)  # all different
        # ε ~ U(0, epsilon) over the whole range: a narrower or shifted range fails the KS test
        eps = np.abs(ratio[:, 0] - 1.0)
        assert stats.kstest(eps, stats.uniform(0.0, cfg.epsilon).cdf).pvalue > 1e-3
    again = augment(df, h, cfg, np.random.default_rng(1))
    pd.testing.assert_frame_equal(out, again)


@pytest.mark.parametrize(("k_fail", "k_hold"), [(1, 4), (4, 1), (2, 2), (1, 1)])
def test_augmentation_multiplicities_per_label(k_fail, k_hold):
    """Each label is copied to its own total multiplicity, whatever the other's (1 = no copy),
    and the result has a fresh 0..n-1 index."""
    h = 2
    rng = np.random.default_rng(9)
    df = pd.DataFrame(rng.normal(size=(12, 3 * h)), columns=window_columns(h))
    df["label"] = (np.arange(12) % 3 == 0).astype(np.int8)
    df.index = np.arange(100, 112)  # the caller's index is not kept
    cfg = AugmentConfig(
        epsilon=0.1, augment_failure=k_fail, augment_success=k_hold, symmetry="none"
    )
    out = augment(df, h, cfg, np.random.default_rng(2))
    assert (out["label"] == 1).sum() == 4 * k_fail
    assert (out["label"] == 0).sum() == 8 * k_hold
    assert out["augmented"].sum() == 4 * (k_fail - 1) + 8 * (k_hold - 1)
    assert out.index.equals(pd.RangeIndex(len(out)))


def test_augmentation_names_missing_columns():
    df = pd.DataFrame({"s0_x": [1.0], "s0_y": [0.0], "label": [1]})
    cfg = AugmentConfig(epsilon=0.1, augment_failure=2, augment_success=2, symmetry="none")
    with pytest.raises(ValueError, match=r"lacks columns \['s0_z'\]"):
        augment(df, 1, cfg, np.random.default_rng(0))


def test_symmetry_augmentation_rotates_or_mirrors_the_lateral_force():
    h = 6
    rng = np.random.default_rng(7)
    cols = window_columns(h)
    df = pd.DataFrame(rng.normal(size=(40, 3 * h)), columns=cols)
    df["label"] = (np.arange(40) % 4 == 0).astype(np.int8)
    cfg = AugmentConfig(epsilon=0.05, augment_failure=30, augment_success=4, symmetry="d4")
    out = augment(df, h, cfg, np.random.default_rng(2))
    assert len(out) == 30 * 10 + 4 * 30
    seen = set()
    for label in (1, 0):
        orig = df[df["label"] == label][cols].to_numpy().reshape(-1, h, 3)
        copies = out[out["augmented"] & (out["label"] == label)][cols].to_numpy()
        copies = copies.reshape(-1, len(orig), h, 3)
        for copy in copies:
            # s_z only scaled; |s_xy| scaled by the same factor; the map is a signed permutation
            ratio = copy[:, :, 2] / orig[:, :, 2]
            np.testing.assert_allclose(ratio, ratio[:, :1] * np.ones_like(ratio), rtol=1e-12)
            norm_ratio = np.linalg.norm(copy[:, :, :2], axis=2) / np.linalg.norm(
                orig[:, :, :2], axis=2
            )
            np.testing.assert_allclose(norm_ratio, ratio, rtol=1e-9)
            for o, c, r in zip(orig, copy, ratio[:, 0], strict=True):
                candidates = [
                    g
                    for g in augment_module.SYMMETRIES["d4"]
                    if np.allclose(c[:, :2], r * o[:, :2] @ g.T, rtol=1e-9)
                ]
                assert candidates, "copy is not a D4 image of its original"
                seen.add(tuple(candidates[0].ravel()))
    assert len(seen) == 8, "all eight symmetries should occur"
    with pytest.raises(ValueError, match="symmetry"):
        AugmentConfig(epsilon=0.05, augment_failure=30, augment_success=4, symmetry="c6")


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("epsilon", 0.0, r"'epsilon' must be in \(0, 1\), got 0.0"),
        ("epsilon", 1.0, r"'epsilon' must be in \(0, 1\), got 1.0"),
        ("epsilon", 1.5, r"'epsilon' must be in \(0, 1\), got 1.5"),
        ("augment_failure", 0, r"'augment_failure' must be ≥ 1, got 0"),
        ("augment_success", -2, r"'augment_success' must be ≥ 1, got -2"),
    ],
)
def test_augment_config_validation_names_field_and_value(field, value, message):
    good = {"epsilon": 0.05, "augment_failure": 30, "augment_success": 4, "symmetry": "none"}
    with pytest.raises(ValueError, match=message):
        AugmentConfig(**{**good, field: value})
    AugmentConfig(**{**good, "epsilon": 0.999})  # the open interval's inside is accepted


def test_d4_is_the_squares_symmetry_group():
    """Independent of the module's construction: eight distinct integer orthogonal matrices,
    four rotations (det +1) and four mirrors (det −1), closed under composition."""
    group = augment_module._d4_matrices()
    assert group.shape == (8, 2, 2)
    assert np.array_equal(group, np.round(group))
    for g in group:
        np.testing.assert_array_equal(g @ g.T, np.eye(2))
    assert sorted(np.round(np.linalg.det(group)).astype(int)) == [-1] * 4 + [1] * 4
    keys = {tuple(g.astype(int).ravel()) for g in group}
    assert len(keys) == 8
    assert all(tuple((a @ b).astype(int).ravel()) in keys for a in group for b in group)
    assert np.array_equal(augment_module.SYMMETRIES["d4"], group)


def test_label_dataset_end_to_end(tmp_path):
    robot = load_robot_from_params(load_params())
    root = tmp_path / "raw"
    truth = {}
    for i in range(20):
        t_fail = 0.3 + 0.04 * i if i % 3 == 0 else None
        mass = [1.3, 1.5][i % 2]
        make_log(root, f"lift_{i:02d}", seed=i, t_fail=t_fail, mass_kg=mass)
        truth[f"lift_{i:02d}"] = t_fail
    ing = ingest_directories([root], robot, INGEST)
    lifts = ing.lifts
    # lift_19 never had a grasp: its sensor reads atmosphere throughout
    pressure = ing.pressure.copy()
    pressure.loc[pressure["lift_id"] == "lift_19", "p_kpa"] = P_ATM_KPA - 0.2
    cfg = AugmentConfig(epsilon=0.05, augment_failure=30, augment_success=4, symmetry="none")
    det, tables = label_dataset(
        ing.samples, pressure, lifts, [6, 1, 6], 0.024, DET, 0.8, cfg, np.random.default_rng(3)
    )
    assert list(tables) == [1, 6]
    # one detection row per lift, in the lifts' order, with the detector's own outcome
    assert det["lift_id"].tolist() == lifts["lift_id"].tolist()
    for row in det.itertuples(index=False):
        g = pressure[pressure["lift_id"] == row.lift_id]
        d = DET.detect(g["t_s"].to_numpy(), g["p_kpa"].to_numpy())
        assert (row.status, row.failed) == (d.status, d.failed)
        np.testing.assert_allclose(
            [row.t_loss_s, row.p_hold_kpa, row.noise_kpa, row.vacuum_kpa, row.p_end_kpa],
            [d.t_loss_s, d.p_hold_kpa, d.noise_kpa, d.vacuum_kpa, d.p_end_kpa],
        )
    split = dict(zip(det["lift_id"], det["split"], strict=True))
    assert split.pop("lift_19") == "none"
    assert set(split.values()) == {"train", "test"}
    assert sum(v == "test" for v in split.values()) == 4  # 20 % of 19, stratified
    for h, splits in tables.items():
        train, test = splits["train"], splits["test"]
        assert set(train["lift_id"]) == {k for k, v in split.items() if v == "train"}
        assert set(test["lift_id"]) == {k for k, v in split.items() if v == "test"}
        assert "split" not in train.columns
        assert "split" not in test.columns
        assert test.index.tolist() == list(range(len(test)))
        columns = [*window_columns(h), "mass_kg", "label", "lift_id", "t_end_s", "augmented"]
        assert list(test.columns) == columns  # no column left from the index
        assert list(train.columns) == list(test.columns)
        assert test["augmented"].dtype == bool
        # the original windows are windows_frame's, one set per lift; a failure window appears
        # 30 times in all (29 copies), a held one 4 times (3 copies)
        frame = windows_frame(ing.samples, det, h, 0.024)
        original = train[~train["augmented"]]
        assert len(original) == int(frame["lift_id"].map(split).eq("train").sum())
        n_fail, n_hold = (original["label"] == 1).sum(), (original["label"] == 0).sum()
        assert n_fail > 0
        assert train["augmented"].sum() == 29 * n_fail + 3 * n_hold
    acc = detection_accuracy(det, PERIOD, 0.024)
    assert acc["held_labelled_failed"] == 0
    assert acc["failures_missed"] == 0
    assert acc["n_true_failures"] == sum(v is not None for v in truth.values())
    # synthetic truth = start of the venting (tau 15 ms): 95 % of the rise is 45 ms later
    assert acc["vs_separation"]["within_2_t_step"] == 1.0
    assert 0.03 < acc["vs_separation"]["error_median_s"] < 0.05
    for h, splits in tables.items():
        train, test = splits["train"], splits["test"]
        assert not set(train["lift_id"]) & set(test["lift_id"])
        assert not test["augmented"].any()
        assert [c for c in train.columns if c.startswith("s")] == window_columns(h)
        # exactly one label-1 window per failed lift, at its end
        for lift_id, g in pd.concat([train[~train["augmented"]], test]).groupby("lift_id"):
            if truth[lift_id] is None:
                assert g["label"].sum() == 0
            else:
                assert g["label"].sum() == 1
                assert g.loc[g["label"] == 1, "t_end_s"].item() == g["t_end_s"].max()
    n6 = len(tables[6]["test"])
    n1 = len(tables[1]["test"])
    assert n6 == n1  # same split and windows for every h


def test_summary_counts_per_split_label_and_mass():
    """Counted by hand from a small table: rows, distinct lifts, labels, augmented rows, and per
    mass (keys as printed by ``%g``) its labels and lifts."""
    train = pd.DataFrame(
        {
            "lift_id": ["a", "a", "a", "b", "c", "c"],
            "label": [0, 0, 1, 0, 1, 1],
            "augmented": [False, True, False, False, True, True],
            "mass_kg": [1.3, 1.3, 1.3, 1.3, 2.2, 2.2],
        }
    )
    test = pd.DataFrame({"lift_id": ["d"], "label": [1], "augmented": [False], "mass_kg": [1.75]})
    out = summary_counts({"train": train, "test": test})
    assert out == {
        "train": {
            "rows": 6,
            "lifts": 3,
            "label_0": 3,
            "label_1": 3,
            "augmented": 3,
            "per_mass": {
                "1.3": {"label_0": 3, "label_1": 1, "lifts": 2},
                "2.2": {"label_0": 0, "label_1": 2, "lifts": 1},
            },
        },
        "test": {
            "rows": 1,
            "lifts": 1,
            "label_0": 0,
            "label_1": 1,
            "augmented": 0,
            "per_mass": {"1.75": {"label_0": 0, "label_1": 1, "lifts": 1}},
        },
    }
    # plain ints (JSON), not numpy scalars
    assert all(type(v) is int for v in out["train"]["per_mass"]["1.3"].values())
    assert type(out["train"]["augmented"]) is int


def test_static_vacuum_from_detections_excludes_no_grasp_and_non_finite():
    vac = np.arange(1.0, 21.0)  # 20 grasped lifts, V0 = 1..20 kPa
    table = pd.DataFrame(
        {
            "vacuum_kpa": [*vac, 99.0, np.nan, 500.0],
            "status": ["held"] * 10 + ["failed"] * 10 + ["no_grasp", "held", "no_grasp"],
        }
    )
    v = StaticVacuum.from_detections(table)
    assert v.n_lifts == 20
    assert v.median_kpa == pytest.approx(10.5)
    # numpy's default (linear) percentile of 1..20: rank 0.05·19 = 0.95 → 1.95, 0.95·19 → 19.05
    assert v.p5_kpa == pytest.approx(1.95)
    assert v.p95_kpa == pytest.approx(19.05)
    assert v.to_json() == {"median_kpa": 10.5, "p5_kpa": 1.95, "p95_kpa": 19.05, "n_lifts": 20}
    thirds = StaticVacuum(median_kpa=1 / 3, p5_kpa=2 / 3, p95_kpa=10 / 3, n_lifts=4).to_json()
    assert thirds == {"median_kpa": 0.333, "p5_kpa": 0.667, "p95_kpa": 3.333, "n_lifts": 4}


@pytest.mark.parametrize(
    ("table", "message"),
    [
        (pd.DataFrame({"status": ["held"]}), "lifts.csv: column 'vacuum_kpa' is missing"),
        (pd.DataFrame({"vacuum_kpa": [70.0]}), "lifts.csv: column 'status' is missing"),
        (
            pd.DataFrame({"vacuum_kpa": [70.0, np.nan], "status": ["no_grasp", "held"]}),
            "lifts.csv: no grasped lift with a finite 'vacuum_kpa'",
        ),
    ],
)
def test_static_vacuum_names_the_source_and_what_is_wrong(table, message):
    with pytest.raises(ValueError, match=f"^{message}$"):
        StaticVacuum.from_detections(table, "lifts.csv")
    with pytest.raises(ValueError, match=f"^{message.replace('lifts.csv', 'detections')}$"):
        StaticVacuum.from_detections(table)  # the default source name


def _label_settings(**override):
    values = {
        "t_step_s": 0.024,
        "h_values": (1, 6),
        "train_fraction": 0.8,
        "seed": 1,
        "epsilon": 0.1,
        "augment_failure": 2,
        "augment_success": 1,
        "symmetry": "none",
        "detector": DET,
    }
    return LabelSettings(**{**values, **override})


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"h_values": ()}, "'h_values' must be positive history lengths, got ()"),
        ({"h_values": (0, 6)}, "'h_values' must be positive history lengths, got (0, 6)"),
        ({"train_fraction": 0.0}, "'train_fraction' must be in (0, 1), got 0.0"),
        ({"train_fraction": 1.0}, "'train_fraction' must be in (0, 1), got 1.0"),
        ({"epsilon": -0.1}, "epsilon"),
    ],
)
def test_label_settings_validation_names_field_and_value(override, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        _label_settings(**override)


def test_label_settings_accept_the_edges_and_build_the_augmentation():
    s = _label_settings(h_values=(1,), train_fraction=0.01)
    assert s.augment == AugmentConfig(0.1, 2, 1, "none")
    _label_settings(train_fraction=0.99)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"onset_fraction": 0.0}, "'onset_fraction' must be in (0, 1), got 0.0"),
        ({"onset_fraction": 1.0}, "'onset_fraction' must be in (0, 1), got 1.0"),
        ({"lost_fraction": 0.0}, "'lost_fraction' must be in (0, 1), got 0.0"),
        ({"lost_fraction": 1.5}, "'lost_fraction' must be in (0, 1), got 1.5"),
        ({"median_samples": 4}, "'median_samples' must be odd, got 4"),
        ({"median_samples": 0}, "'median_samples' must be odd, got 0"),
        ({"median_samples": -1}, "'median_samples' must be odd, got -1"),
        ({"baseline_s": 0.0}, "'baseline_s' and 'k_sigma' must be > 0, 'confirm_s' >= 0"),
        ({"k_sigma": 0.0}, "'baseline_s' and 'k_sigma' must be > 0, 'confirm_s' >= 0"),
        ({"confirm_s": -0.01}, "'baseline_s' and 'k_sigma' must be > 0, 'confirm_s' >= 0"),
    ],
)
def test_detector_validation_names_field_and_value(override, message):
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        dataclasses.replace(DET, **override)


def test_detector_accepts_the_edges_of_its_ranges():
    edge = dataclasses.replace(
        DET, median_samples=1, confirm_s=0.0, onset_fraction=0.999, lost_fraction=0.001
    )
    assert edge.median_samples == 1
    dataclasses.replace(DET, baseline_s=1e-3, k_sigma=1e-3, onset_fraction=1e-3)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"savgol_window": 4}, "'savgol_window' must be odd and ≥ 3, got 4"),
        ({"savgol_window": 1}, "'savgol_window' must be odd and ≥ 3, got 1"),
        ({"diff_source": "qdd"}, "'diff_source' must be 'q' or 'qd', got 'qdd'"),
        (
            {"diff_source": "q", "savgol_window": 7, "savgol_polyorder": 1},
            "'savgol_polyorder' must be in [2, 6] for diff_source='q', got 1",
        ),
        (
            {"diff_source": "qd", "savgol_window": 7, "savgol_polyorder": 0},
            "'savgol_polyorder' must be in [1, 6] for diff_source='qd', got 0",
        ),
        (
            {"diff_source": "qd", "savgol_window": 7, "savgol_polyorder": 7},
            "'savgol_polyorder' must be in [1, 6] for diff_source='qd', got 7",
        ),
        ({"joint_rate_hz": 0.0}, "'joint_rate_hz' and 'pressure_rate_hz' must be > 0"),
        ({"pressure_rate_hz": -1.0}, "'joint_rate_hz' and 'pressure_rate_hz' must be > 0"),
        ({"pressure_rate_hz": 0.0}, "'joint_rate_hz' and 'pressure_rate_hz' must be > 0"),
        ({"joint_max_gap_s": 0.0}, "'joint_max_gap_s' must be in (0, 10] s, got 0.0"),
        ({"pressure_max_gap_s": 10.5}, "'pressure_max_gap_s' must be in (0, 10] s, got 10.5"),
        ({"coverage_tol_s": float("nan")}, "'coverage_tol_s' must be in (0, 10] s, got nan"),
    ],
)
def test_ingest_config_validation_names_field_and_value(override, message):
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        dataclasses.replace(INGEST, **override)


def test_ingest_config_accepts_the_edges_of_its_ranges():
    dataclasses.replace(INGEST, diff_source="q", savgol_window=3, savgol_polyorder=2)
    dataclasses.replace(INGEST, diff_source="qd", savgol_window=3, savgol_polyorder=1)
    dataclasses.replace(INGEST, diff_source="qd", savgol_window=5, savgol_polyorder=4)
    dataclasses.replace(INGEST, joint_max_gap_s=10.0, pressure_max_gap_s=1e-6, coverage_tol_s=10.0)
    dataclasses.replace(INGEST, joint_rate_hz=0.5, pressure_rate_hz=0.5)  # any rate above 0


def _linear_samples(lift_id: str, slope: float, t_end: float) -> pd.DataFrame:
    """Interim samples at 8 ms with s = (slope·t, −slope·t, −9.81 + t): easy to interpolate by
    hand."""
    t = np.arange(-0.04, t_end + 1e-9, 0.008)
    return pd.DataFrame(
        {"lift_id": lift_id, "t_s": t, "s_x": slope * t, "s_y": -slope * t, "s_z": -9.81 + t}
    )


def test_windows_frame_assembles_every_usable_lift_in_table_order():
    """Lifts in the table's order (not sorted), ``no_grasp`` skipped, a loss before the motion
    start giving no rows; each row's window is the hand-interpolated linear signal, oldest
    first, padded with s_0; a fresh 0..n−1 index."""
    samples = pd.concat(
        [
            _linear_samples("z_held", 1.0, 0.05),
            _linear_samples("a_failed", 2.0, 0.20),
            _linear_samples("m_none", 3.0, 0.10),
            _linear_samples("b_early", 4.0, 0.10),
            _linear_samples("c_one", 5.0, 0.10),
        ]
    )
    lifts = pd.DataFrame(
        {
            "lift_id": ["z_held", "a_failed", "m_none", "b_early", "c_one"],
            "mass_kg": [1.3, 2.2, 1.5, 1.7, 1.9],
            "status": ["held", "failed", "no_grasp", "failed", "failed"],
            "t_loss_s": [np.nan, 0.05, np.nan, -0.01, 0.01],
        }
    )
    h, step = 2, 0.024
    frame = windows_frame(samples, lifts, h, step)
    assert list(frame.columns) == [*window_columns(h), "mass_kg", "label", "lift_id", "t_end_s"]
    assert frame.index.tolist() == list(range(len(frame)))
    # held: ends 0, 0.024, 0.048 (log to 0.05); failed at 0.05: ends 0, 0.024, 0.048, label 1
    # last; failed at 0.01: one window, ending at 0, labelled 1
    assert frame["lift_id"].tolist() == ["z_held"] * 3 + ["a_failed"] * 3 + ["c_one"]
    assert frame["mass_kg"].tolist() == [1.3] * 3 + [2.2] * 3 + [1.9]
    assert frame["label"].tolist() == [0, 0, 0, 0, 0, 1, 1]
    np.testing.assert_allclose(frame["t_end_s"], [0.0, 0.024, 0.048] * 2 + [0.0], atol=1e-12)
    for slope, rows in ((1.0, frame.iloc[:3]), (2.0, frame.iloc[3:6])):
        for t_end, (_, row) in zip((0.0, 0.024, 0.048), rows.iterrows(), strict=True):
            for j, t in enumerate((max(t_end - step, 0.0), t_end)):
                assert row[f"s{j}_x"] == pytest.approx(slope * t, abs=1e-12)
                assert row[f"s{j}_y"] == pytest.approx(-slope * t, abs=1e-12)
                assert row[f"s{j}_z"] == pytest.approx(-9.81 + t, abs=1e-12)
    assert frame.iloc[6][window_columns(h)].tolist() == pytest.approx([0.0, 0.0, -9.81] * 2)


def test_windows_frame_without_usable_lifts_has_the_columns_and_no_rows():
    samples = _linear_samples("x", 1.0, 0.05)
    lifts = pd.DataFrame(
        {"lift_id": ["x"], "mass_kg": [1.5], "status": ["no_grasp"], "t_loss_s": [np.nan]}
    )
    for table in (lifts, lifts.assign(status="failed", t_loss_s=-0.02)):
        frame = windows_frame(samples, table, 3, 0.024)
        assert frame.empty
        assert list(frame.columns) == [*window_columns(3), "mass_kg", "label", "lift_id", "t_end_s"]


def _truth_table() -> pd.DataFrame:
    """Six lifts with truth and one without: 4 true failures (one missed, one detected), a held
    lift labelled failed, a correctly held one; errors vs separation +0.005, −0.020, +0.100 s."""
    nan = np.nan
    return pd.DataFrame(
        {
            "lift_id": list("abcdefg"),
            "truth_failed": [True, True, True, True, False, False, None],
            "failed": [True, True, True, False, True, False, True],
            "t_loss_s": [0.505, 0.480, 0.700, nan, 0.300, nan, 0.4],
            "truth_t_fail_s": [0.500, 0.500, 0.600, 0.550, nan, nan, nan],
            "truth_t_vent_s": [0.510, 0.470, 0.690, 0.560, nan, nan, nan],
        }
    )


def test_detection_accuracy_counts_and_timing_by_hand():
    acc = detection_accuracy(_truth_table(), pressure_period_s=0.006, t_step_s=0.024)
    sep, vent = acc.pop("vs_separation"), acc.pop("vs_venting")
    assert acc == {
        "n_lifts_with_truth": 6,
        "n_true_failures": 4,
        "n_true_held": 2,
        "held_labelled_failed": 1,
        "failures_missed": 1,
        "pressure_period_s": 0.006,
        "joint_period_s": 0.008,
        "t_step_s": 0.024,
    }
    # errors vs separation: +0.005, −0.020, +0.100; fractions over the 4 true failures
    assert sep["within_2_pressure_periods"] == pytest.approx(1 / 4)  # |e| ≤ 0.012
    assert sep["within_2_joint_periods"] == pytest.approx(1 / 4)  # ≤ 0.016
    assert sep["within_2_t_step"] == pytest.approx(2 / 4)  # ≤ 0.048
    assert sep["error_median_s"] == pytest.approx(0.005)
    assert sep["error_min_s"] == pytest.approx(-0.020)
    assert sep["error_max_s"] == pytest.approx(0.100)
    # |e| sorted 0.005, 0.020, 0.100: the 95th percentile at rank 1.9
    assert sep["error_abs_p95_s"] == pytest.approx(0.020 + 0.9 * 0.080)
    # vs venting: −0.005, +0.010, +0.010
    assert vent["within_2_pressure_periods"] == pytest.approx(3 / 4)
    assert vent["error_median_s"] == pytest.approx(0.010)
    assert vent["error_min_s"] == pytest.approx(-0.005)
    assert vent["error_max_s"] == pytest.approx(0.010)


def test_detection_accuracy_tolerance_is_inclusive_and_scales_with_the_periods():
    table = pd.DataFrame(
        {
            "truth_failed": [True, True],
            "failed": [True, True],
            "t_loss_s": [0.512, 0.5161],  # exactly 2 pressure periods late; just past 2 joint
            "truth_t_fail_s": [0.5, 0.5],
        }
    )
    acc = detection_accuracy(table, pressure_period_s=0.006, t_step_s=0.01, joint_period_s=0.008)
    assert acc["vs_separation"]["within_2_pressure_periods"] == 0.5
    assert acc["vs_separation"]["within_2_joint_periods"] == 0.5
    assert acc["vs_separation"]["within_2_t_step"] == 1.0
    # t_step 7 ms: 16.1 ms late is past 2 of them (14 ms), though within 3
    acc = detection_accuracy(table, pressure_period_s=0.006, t_step_s=0.007)
    assert acc["vs_separation"]["within_2_t_step"] == 0.5
    assert "vs_venting" not in acc
    assert acc["joint_period_s"] == 0.008


def test_detection_accuracy_without_truth_or_failures():
    table = _truth_table()
    assert detection_accuracy(table.drop(columns="truth_failed"), 0.006, 0.024) is None
    assert detection_accuracy(table.assign(truth_failed=None), 0.006, 0.024) is None
    held = pd.DataFrame(
        {
            "truth_failed": [False],
            "failed": [False],
            "t_loss_s": [np.nan],
            "truth_t_fail_s": [np.nan],
        }
    )
    acc = detection_accuracy(held, 0.006, 0.024)
    # no failure: the fractions are undefined (None), no error statistics
    assert acc["vs_separation"] == {
        "within_2_pressure_periods": None,
        "within_2_joint_periods": None,
        "within_2_t_step": None,
    }
    assert acc["n_true_failures"] == 0
    table_no_vent = _truth_table().assign(truth_t_vent_s=np.nan)
    assert "vs_venting" not in detection_accuracy(table_no_vent, 0.006, 0.024)


# ------------------------------------------------ the loss rule on noise-free traces, by hand

STEP = 0.006


def _steps(t_vent: float | None, t_end: float = 1.0, hold: float = 70.0, vented: float = 100.0):
    """A noise-free trace at 6 ms from −0.3 s: ``hold`` kPa, then a linear rise over 3 samples
    to ``vented`` from ``t_vent`` on (None: held throughout)."""
    t = np.round(-0.3 + STEP * np.arange(round((t_end + 0.3) / STEP) + 1), 9)
    p = np.full(t.shape, hold)
    if t_vent is not None:
        k = int(np.searchsorted(t, t_vent))
        ramp = np.array([0.25, 0.5, 0.75])
        p[k : k + 3] = hold + ramp * (vented - hold)
        p[k + 3 :] = vented
    return t, p


def test_a_vent_is_found_with_every_field_of_the_detection():
    t, p = _steps(0.402)
    d = DET.detect(t, p)
    assert d.status == "failed"
    assert d.failed
    assert d.p_hold_kpa == 70.0
    assert d.noise_kpa == 0.0
    assert d.vacuum_kpa == pytest.approx(P_ATM_KPA - 70.0)
    assert d.p_end_kpa == 100.0
    # λ = 0.25, 0.5, 0.75, 1 at 0.402, 0.408, 0.414, 0.420 (after the 3-sample median: the same
    # ramp); the 0.95 level is crossed between 0.414 (0.75) and 0.420 (1.0): 0.8 of the way
    assert d.t_loss_s == pytest.approx(0.414 + 0.8 * STEP, abs=1e-12)


def test_a_loss_shorter_than_the_confirmation_is_held():
    """The trace ends lost, but for less than ``confirm_s`` (50 ms): not confirmed, held; every
    field is the held lift's."""
    t, p = _steps(1.0 - 0.030)
    d = DET.detect(t, p)
    assert (d.status, d.failed) == ("held", False)
    assert math.isnan(d.t_loss_s)
    assert math.isnan(d.p_end_kpa)
    assert d.p_hold_kpa == 70.0
    assert d.noise_kpa == 0.0
    assert d.vacuum_kpa == pytest.approx(P_ATM_KPA - 70.0)
    # lost for 54 ms (from the ramp's 0.75 sample on): confirmed
    t, p = _steps(1.0 - 0.066)
    assert DET.detect(t, p).status == "failed"


def test_a_held_trace_reports_its_levels():
    t, p = _steps(None)
    p = p + np.where(t < 0, 0.0, 1.0)  # a 1 kPa step during the motion: far from the lost level
    d = DET.detect(t, p)
    assert (d.status, d.failed) == ("held", False)
    assert (d.p_hold_kpa, d.noise_kpa) == (70.0, 0.0)
    assert d.vacuum_kpa == pytest.approx(P_ATM_KPA - 70.0)
    assert math.isnan(d.t_loss_s)
    assert math.isnan(d.p_end_kpa)


def test_the_baseline_is_the_last_window_before_the_motion():
    """p_hold and σ come from the samples in [t_last_pre − baseline_s, 0) (69/70/71 kPa,
    median 70, MAD 1): older samples (60 kPa) and the motion's (75 kPa) are not in it; without
    3 pre-motion samples, the first ``baseline_s`` of the log."""
    t, p = _steps(None)
    p = p.copy()
    window = (t < 0) & (t >= t[t < 0][-1] - 0.1 - 1e-12)
    p[t < 0] = 60.0
    p[window] = np.resize([69.0, 70.0, 71.0], int(window.sum()))
    p[t >= 0] = 75.0
    d = DET.detect(t, p)
    assert d.p_hold_kpa == 70.0
    assert d.noise_kpa == pytest.approx(1.4826)
    assert d.status == "held"  # 75 kPa during the motion: 5 of 31 kPa lost, not half
    # no pre-motion part: the first 0.1 s of the log
    t2 = t[t >= 0]
    p2 = np.where(t2 <= t2[0] + 0.1, 72.0, 73.0)
    d2 = DET.detect(t2, p2)
    assert d2.p_hold_kpa == 72.0
    assert d2.status == "held"
    # two pre-motion samples are not a baseline either
    t3 = t[t >= -0.012]
    p3 = np.where(t3 < 0, 65.0, np.where(t3 <= t3[0] + 0.1, 72.0, 73.0))
    assert DET.detect(t3, p3).p_hold_kpa == 72.0


def test_no_grasp_threshold_and_trace_validation():
    t, p = _steps(None, hold=P_ATM_KPA - 5.0)  # exactly the minimum vacuum: a grasp
    assert DET.detect(t, p).status == "held"
    t, p = _steps(None, hold=P_ATM_KPA - 4.99)
    d = DET.detect(t, p)
    assert d.status == "no_grasp"
    assert math.isnan(d.t_loss_s)
    assert d.vacuum_kpa == pytest.approx(4.99)
    for bad_t, bad_p in (
        (np.zeros(5), np.zeros(4)),
        (np.zeros((3, 2)), np.zeros((3, 2))),
        (np.arange(2.0), np.zeros(2)),
    ):
        with pytest.raises(
            ValueError, match=r"^pressure trace: need matching 1-D arrays of ≥ 3 samples"
        ):
            DET.detect(bad_t, bad_p)
    t, p = _steps(None)
    assert DET.detect(t[:3], p[:3]).status == "held"  # 3 samples are enough
    assert DET.detect(t.astype(np.float32), p.astype(int)).p_hold_kpa == 70.0


def test_the_lost_level_is_inclusive():
    """A final plateau of exactly ``lost_fraction`` of the vacuum gone counts as lost."""
    hold = 69.325  # the lost level 69.325 + 16 kPa is exact in binary
    v0 = P_ATM_KPA - hold
    assert (hold + 0.5 * v0) - hold == 0.5 * v0
    t, p = _steps(0.5, hold=hold, vented=hold + 0.5 * v0)
    assert DET.detect(t, p).status == "failed"
    t, p = _steps(0.5, hold=hold, vented=hold + 0.5 * v0 - 1e-6)
    assert DET.detect(t, p).status == "held"


def test_lift_windows_edges_and_types():
    t = np.arange(-0.016, 0.1, 0.008)
    s = np.column_stack([t, 2 * t, 3 * t])
    with pytest.raises(ValueError, match=r"^h must be ≥ 1 and t_step > 0, got h=0, t_step=0.024$"):
        lift_windows(t, s, 0, 0.024, None)
    with pytest.raises(ValueError, match=r"^h must be ≥ 1 and t_step > 0, got h=2, t_step=0.0$"):
        lift_windows(t, s, 2, 0.0, None)
    with pytest.raises(ValueError, match=r"^samples start at 0.008 s, after the motion start"):
        lift_windows(t[3:], s[3:], 2, 0.024, None)
    x, y, t_end = lift_windows(t[2:], s[2:], 2, 0.024, None)  # starting exactly at 0 is fine
    assert t_end[0] == 0.0
    x, y, t_end = lift_windows(t, s, 2, 0.024, 0.0)  # a loss at the motion start: one window
    assert x.shape == (1, 2, 3)
    assert y.tolist() == [1]
    assert y.dtype == np.int8
    x, y, t_end = lift_windows(t, s, 3, 0.024, -0.001)  # before the motion start: none
    assert (x.shape, y.shape, t_end.shape) == ((0, 3, 3), (0,), (0,))
    assert y.dtype == np.int8
    # a loss after the log's end is cut at the end
    x, y, t_end = lift_windows(t, s, 1, 0.024, 5.0)
    assert t_end[-1] == pytest.approx(0.096)
    assert y[-1] == 1
    x, y, _ = lift_windows(t.astype(int), s.astype(int), 1, 0.024, None)
    assert x.dtype == float


def test_split_lifts_edges():
    lifts = pd.DataFrame(
        {
            "lift_id": [f"l{i}" for i in range(6)],
            "mass_kg": [1.3, 1.3, 1.3, 1.5, 1.5, 2.2],
            "failed": [False, False, False, True, True, False],
        }
    )
    for bad in (0.0, 1.0, 1.5):
        with pytest.raises(
            ValueError, match=f"^label.train_fraction must be in \\(0, 1\\), got {bad}$"
        ):
            split_lifts(lifts, bad, np.random.default_rng(0))
    split = split_lifts(lifts, 0.01, np.random.default_rng(0))
    # groups of 2 and 3 keep at least one lift on each side; a group of 1 goes where rounding says
    by_group = {(1.3, False): ["l0", "l1", "l2"], (1.5, True): ["l3", "l4"]}
    for ids in by_group.values():
        assert sorted(split[i] for i in ids).count("train") == 1
    assert split["l5"] == "test"  # round(0.01) = 0 lifts of 1 to train
    split = split_lifts(lifts, 0.99, np.random.default_rng(0))
    for ids in by_group.values():
        assert sorted(split[i] for i in ids).count("test") == 1
    assert split["l5"] == "train"


# ------------------------------------- the loss rule's branches and edges, on exact-binary traces


def _det(**override):
    return dataclasses.replace(DET, **override)


def test_a_trace_lost_from_its_first_sample_fails_at_the_first_sample():
    """No pre-motion samples and a baseline of one sample (the first ``baseline_s`` of the log);
    the 3-sample median *mirrors* at the edge (pf[0] = median(p1, p0, p1) = p1), so the vent
    right after the first sample makes every filtered sample lost: the loss is at t[0], and
    the rise's shape does not move it (λ at t[0] is 2/3, below the 0.95 level)."""
    t = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    d = DET.detect(t, np.array([70.0, 100.0, 100.0, 100.0, 100.0]))
    assert (d.status, d.failed, d.t_loss_s) == ("failed", True, 0.0)
    assert (d.p_hold_kpa, d.noise_kpa, d.p_end_kpa) == (70.0, 0.0, 100.0)
    assert d.vacuum_kpa == pytest.approx(P_ATM_KPA - 70.0)
    d = DET.detect(t + 0.5, np.array([70.0, 90.0, 90.0, 100.0, 100.0]))
    assert (d.status, d.t_loss_s, d.p_end_kpa) == ("failed", 0.5, 100.0)
    # with scipy's default 'reflect' edge, pf[0] = median(p0, p0, p1) = 70 would not be lost
    d = DET.detect(t, np.array([70.0, 100.0, 70.0, 70.0, 70.0]))
    assert d.status == "held"


def test_a_loss_at_the_last_sample_is_confirmed_by_a_zero_confirmation_time():
    """With ``confirm_s`` 0, one lost sample at the end is a loss; one lost sample before the
    end that recovers is not."""
    t = np.arange(-0.25, 1.0, 0.125)  # exact in binary; 3 pre-motion samples at −0.25 … 0
    p = np.full(t.shape, 70.0)
    p[-1] = 100.0  # no median filter (median_samples 1): the last sample alone is lost
    det = _det(confirm_s=0.0, median_samples=1)
    d = det.detect(t, p)
    assert (d.status, d.p_end_kpa) == ("failed", 100.0)
    # λ: 0 at t[-2], 1 at t[-1]: the 0.95 level is crossed 0.95 of the way
    assert d.t_loss_s == pytest.approx(t[-2] + 0.95 * 0.125, abs=1e-12)
    p[-1], p[-2] = 70.0, 100.0
    assert det.detect(t, p).status == "held"


def test_the_confirmation_time_is_inclusive_and_the_end_level_is_its_median():
    """Lost from t = 0.5 (the last not-lost sample is 0.375) to 1.0: exactly ``confirm_s`` =
    0.5 s of loss is confirmed; p_end is the median of the filtered samples of the last
    ``confirm_s`` (0.5, 0.625, …, 1.0: 100, 100, 104, 104, 110 → 104), the boundary sample
    included."""
    t = np.arange(-0.25, 1.0 + 1e-12, 0.125)
    p = np.full(t.shape, 70.0)
    late = t >= 0.5
    p[late] = [100.0, 100.0, 104.0, 104.0, 110.0]
    det = _det(confirm_s=0.5, median_samples=1)
    d = det.detect(t, p)
    assert (d.status, d.p_end_kpa) == ("failed", 104.0)
    lam = (100.0 - 70.0) / (104.0 - 70.0)  # λ at 0.5 and 0.625: 0.882, below the 0.95 level
    assert lam < 0.95
    # 0.95 of the 34 kPa rise (102.3 kPa) is first reached at 0.75 (104), after 0.625 (100)
    frac = (0.95 - lam) / (1.0 - lam)
    assert d.t_loss_s == pytest.approx(0.625 + frac * 0.125, abs=1e-12)
    assert _det(confirm_s=0.5 + 1e-9, median_samples=1).detect(t, p).status == "held"


def test_the_onset_is_the_first_crossing_of_the_final_lost_run():
    """A partial leak just before the final loss (above the onset level, below the lost level)
    and a dip on the final plateau (below the onset level, still lost) do not move the loss
    time: it is the first crossing of the level once the final lost run has begun."""
    t = np.arange(-0.25, 1.5, 0.125)
    p = np.full(t.shape, 70.0)
    v0 = P_ATM_KPA - 70.0  # 31.325 kPa; p_end 100: a rise of 30 kPa
    p[t == 0.375] = 86.5  # λ 0.55 ≥ 0.5, but 16.5 kPa < 0.8·v0: not lost (a leak that recovered)
    p[t == 0.625] = 97.0  # 27 kPa ≥ 0.8·v0: the final lost run begins, λ 0.9
    p[t == 0.75] = 95.5  # lost, λ 0.85
    p[t == 0.875] = 95.2  # lost (25.2 kPa), λ 0.84
    p[t >= 1.0] = 100.0
    assert 25.2 >= 0.8 * v0 > 16.5
    det = _det(median_samples=1, lost_fraction=0.8, onset_fraction=0.5, confirm_s=0.0)
    d = det.detect(t, p)
    assert (d.status, d.p_end_kpa) == ("failed", 100.0)
    crossing = 0.5 + (0.5 / 0.9) * 0.125  # λ 0 at 0.5, 0.9 at 0.625
    assert d.t_loss_s == pytest.approx(crossing, abs=1e-12)
    # lost from 9.4 kPa on: the dip at 0.75 (λ 0.4 < 0.5) is still in the final lost run
    p[t == 0.375] = 70.0
    p[t == 0.75] = 82.0
    assert 0.3 * v0 <= 12.0
    d = _det(median_samples=1, lost_fraction=0.3, onset_fraction=0.5, confirm_s=0.0).detect(t, p)
    assert d.t_loss_s == pytest.approx(crossing, abs=1e-12)


def _noisy_baseline(t: np.ndarray, hold: float, mad: float) -> np.ndarray:
    """Pre-motion samples alternating hold − mad, hold, hold + mad (median hold, MAD mad)."""
    p = np.full(t.shape, hold)
    pre = np.flatnonzero(t < 0)
    p[pre] = hold + mad * np.resize([-1.0, 0.0, 1.0], pre.size)
    return p


@pytest.mark.parametrize(
    ("onset", "level"),
    [(0.2, 0.3), (0.8, 0.7), (0.5, 0.5)],  # margin 0.3 binds from below, from above, not at all
)
def test_the_onset_level_keeps_k_sigma_of_noise_from_both_ends(onset, level):
    """level = clip(onset_fraction, m, 1 − m), m = k_sigma·σ / rise: a 40 kPa linear rise over
    0.25 s after a baseline of MAD 1 kPa (σ = 1.4826 kPa) with k_sigma = 8.094…, so m = 0.3."""
    t = np.arange(-0.25, 1.5, 1.0 / 64)
    p = _noisy_baseline(t, 60.0, 1.0)
    ramp = (t >= 0.5) & (t <= 0.75)
    p[ramp] = 60.0 + 40.0 * (t[ramp] - 0.5) / 0.25
    p[t > 0.75] = 100.0
    k_sigma = 0.3 * 40.0 / 1.4826
    det = _det(median_samples=1, baseline_s=0.25, k_sigma=k_sigma, onset_fraction=onset)
    d = det.detect(t, p)
    assert (d.status, d.p_hold_kpa, d.p_end_kpa) == ("failed", 60.0, 100.0)
    assert d.noise_kpa == pytest.approx(1.4826)
    assert d.t_loss_s == pytest.approx(0.5 + level * 0.25, abs=1e-9)


def test_three_pre_motion_samples_are_a_baseline_and_its_window_is_inclusive():
    """Exactly three samples before the motion make the baseline (not the first ``baseline_s``
    of the log, which here reaches into the motion); the window [t_last − baseline_s, t_last]
    includes its lower edge."""
    t = np.arange(-0.375, 1.0, 0.125)  # pre-motion: −0.375, −0.25, −0.125
    p = np.full(t.shape, 75.0)
    p[t < 0] = [71.0, 70.0, 69.5]
    d = _det(baseline_s=0.25).detect(t, p)  # window −0.375 … −0.125, all three: median 70
    assert d.p_hold_kpa == 70.0
    assert d.noise_kpa == pytest.approx(1.4826 * 0.5)
    d = _det(baseline_s=0.125).detect(t, p)  # −0.25 … −0.125: median of 70, 69.5
    assert d.p_hold_kpa == 69.75
    # four pre-motion samples, window of 0.25 s: the oldest one (60 kPa) is not in it
    t4 = np.arange(-0.5, 1.0, 0.125)
    p4 = np.full(t4.shape, 75.0)
    p4[t4 < 0] = [60.0, 71.0, 70.0, 69.5]
    assert _det(baseline_s=0.25).detect(t4, p4).p_hold_kpa == 70.0


def test_without_pre_motion_samples_the_baseline_is_the_first_baseline_s_inclusive():
    t = np.arange(0.0, 1.0, 0.25)
    p = np.array([60.0, 60.5, 61.0, 61.5])
    d = _det(baseline_s=0.5).detect(t, p)  # 0, 0.25, 0.5: median 60.5
    assert d.p_hold_kpa == 60.5
    assert d.status == "held"


def test_single_precision_traces_are_detected_in_double_precision():
    """A recorder writing float32 gets the same detection as its values in float64."""
    t64 = np.round(np.arange(-0.3, 1.0, STEP), 9)
    rng = np.random.default_rng(7)
    p64 = 70.0 + 0.3 * rng.standard_normal(t64.size)
    p64[t64 >= 0.4] += 30.0 * np.clip((t64[t64 >= 0.4] - 0.4) / 0.05, 0.0, 1.0)
    t32, p32 = t64.astype(np.float32), p64.astype(np.float32)
    d32 = DET.detect(t32, p32)
    d64 = DET.detect(t32.astype(np.float64), p32.astype(np.float64))
    assert d32.status == "failed"
    assert dataclasses.astuple(d32) == dataclasses.astuple(d64)
    assert all(type(v) is float for v in dataclasses.astuple(d32)[1:])


def test_noise_larger_than_the_rise_dates_the_loss_to_the_first_sample():
    """k_sigma·σ above the whole rise (σ = 1.4826·3 kPa, 8σ = 35.6 kPa > 30 kPa): the level's
    band [m, 1 − m] is empty, numpy's clip gives 1 − m < 0, every filtered sample is at or above
    it, and the loss cannot be placed after any sample: the lift is failed, dated at the log's
    first sample (an uninformative time: such a sensor cannot time losses)."""
    t = np.arange(-0.25, 1.5, 1.0 / 64)
    p = _noisy_baseline(t, 70.0, 3.0)
    ramp = (t >= 0.5) & (t <= 0.75)
    p[ramp] = 70.0 + 30.0 * (t[ramp] - 0.5) / 0.25
    p[t > 0.75] = 100.0
    det = _det(baseline_s=0.25)
    d = det.detect(t, p)
    assert d.noise_kpa == pytest.approx(1.4826 * 3.0)
    assert det.k_sigma * d.noise_kpa > d.p_end_kpa - d.p_hold_kpa
    assert (d.status, d.t_loss_s, d.p_hold_kpa, d.p_end_kpa) == ("failed", -0.25, 70.0, 100.0)
    assert d.vacuum_kpa == pytest.approx(P_ATM_KPA - 70.0)


def test_a_groups_split_depends_on_its_stratum_not_on_the_other_groups_names():
    """Strata are visited in (mass, outcome) order, so renaming the lifts of one stratum (here
    so that they sort before the other's) does not hand it another stratum's random draw."""
    n = 6

    def table(prefix_light, prefix_heavy):
        return pd.DataFrame(
            {
                "lift_id": [f"{prefix_light}{i}" for i in range(n)]
                + [f"{prefix_heavy}{i}" for i in range(n)],
                "mass_kg": [1.3] * n + [2.2] * n,
                "failed": [False] * n + [True] * n,
            }
        )

    first = split_lifts(table("a", "b"), 0.5, np.random.default_rng(3))
    renamed = split_lifts(table("d", "c"), 0.5, np.random.default_rng(3))  # heavy sorts first
    assert [first[f"a{i}"] for i in range(n)] == [renamed[f"d{i}"] for i in range(n)]
    assert [first[f"b{i}"] for i in range(n)] == [renamed[f"c{i}"] for i in range(n)]
    # the two strata's draws differ, so a swap would show
    assert [first[f"a{i}"] for i in range(n)] != [first[f"b{i}"] for i in range(n)]
