"""Ingestion: a batch never stops on a bad lift, every corruption is rejected, filter accuracy."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil
import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from datasynth import HOME_Q, INGEST, joint_motion, make_log
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.signal import savgol_filter

from gompst.config import load_params
from gompst.data.ingest import (
    IngestResult,
    _filter_error,
    _interp_columns,
    _truth_outcome,
    estimate_derivatives,
    filter_sweep,
    ingest_directories,
    ingest_lift,
    summarise,
    uniform_time_base,
    write_interim,
)
from gompst.data.rawlog import (
    JOINT_COLUMNS,
    JOINTS_FILE,
    META_FILE,
    PRESSURE_FILE,
    JointLimits,
    LogFormatError,
    read_raw_log,
)
from gompst.robot.model import load_robot_from_params
from gompst.robot.specific_force import specific_force


@pytest.fixture(scope="module")
def robot():
    return load_robot_from_params(load_params())


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("template")
    return make_log(root, "lift_good", seed=11, t_fail=0.55)


CFG = INGEST


def test_batch_with_bad_lifts_goes_on(tmp_path: Path, robot):
    root = tmp_path / "raw"
    for i in range(4):
        make_log(root, f"lift_{i}", seed=i, t_fail=None if i % 2 else 0.5)
    (root / "lift_1" / PRESSURE_FILE).unlink()
    meta = json.loads((root / "lift_2" / META_FILE).read_text())
    meta["schema_version"] = 99
    (root / "lift_2" / META_FILE).write_text(json.dumps(meta))
    (root / "not_a_lift").mkdir()
    (root / ".tmp_partial").mkdir()  # hidden: an interrupted atomic write, skipped
    result = ingest_directories([root], robot, CFG)
    assert sorted(result.lifts["lift_id"]) == ["lift_0", "lift_3"]
    assert sorted(result.rejected["lift"]) == ["lift_1", "lift_2", "not_a_lift"]
    kinds = dict(zip(result.rejected["lift"], result.rejected["kind"], strict=True))
    assert kinds == {
        "lift_1": "missing_file",
        "lift_2": "schema_version",
        "not_a_lift": "missing_file",
    }
    # nothing dropped silently: every sample of an accepted lift is there
    for lift_id, n in result.lifts[["lift_id", "n_samples"]].itertuples(index=False):
        assert (result.samples["lift_id"] == lift_id).sum() == n
    out = tmp_path / "interim"
    summary = write_interim(result, out, CFG)
    assert summary["n_accepted"] == 2
    assert summary["n_rejected"] == 3
    rejected = pd.read_csv(out / "rejected.csv")
    assert list(rejected.columns[:3]) == ["lift", "file", "reason"]
    assert rejected.loc[rejected["lift"] == "lift_1", "file"].item() == PRESSURE_FILE
    samples = pd.read_parquet(out / "samples.parquet")
    assert len(samples) == len(result.samples)
    assert {"t_s", "s_x", "s_y", "s_z", "p_kpa", "qdd_5"} <= set(samples.columns)


def test_interim_tables_round_trip_and_the_summary_is_complete(tmp_path: Path, robot):
    """Every interim table reads back equal to the ingestion result (no index column written),
    into a directory created with its parents and re-writable in place; the summary file holds
    the returned summary: counts, rejections by kind, the filter, and per error column its
    median, max and 95th percentile (numpy's linear percentile)."""
    root = tmp_path / "raw"
    for i in range(3):
        make_log(root, f"lift_{i}", seed=40 + i, t_fail=0.6 if i == 1 else None)
    (root / "lift_9").mkdir()  # a folder without files: one rejection
    (root / "lift_8").mkdir()
    result = ingest_directories([root], robot, CFG)
    out = tmp_path / "deep" / "interim"
    for _ in range(2):  # a second write over the first (a re-run) succeeds
        summary = write_interim(result, out, CFG)
    for name, frame in (
        ("samples.parquet", result.samples),
        ("pressure.parquet", result.pressure),
        ("lifts.parquet", result.lifts),
    ):
        back = pd.read_parquet(out / name)
        assert list(back.columns) == list(frame.columns), name
        pd.testing.assert_frame_equal(back, frame.reset_index(drop=True), check_dtype=False)
    rejected = pd.read_csv(out / "rejected.csv")
    assert list(rejected.columns) == list(result.rejected.columns)
    assert sorted(rejected["lift"]) == ["lift_8", "lift_9"]
    errors = pd.read_csv(out / "filter_error.csv")
    assert list(errors.columns) == list(result.filter_errors.columns)
    assert sorted(errors["lift_id"]) == ["lift_0", "lift_1", "lift_2"]
    assert json.loads((out / "summary.json").read_text()) == summary
    assert summary["n_accepted"] == 3
    assert summary["n_rejected"] == 2
    assert summary["rejected_by_kind"] == {"missing_file": 2}
    assert summary["filter"] == {
        "type": "savitzky-golay",
        "window_samples": CFG.savgol_window,
        "polyorder": CFG.savgol_polyorder,
        "diff_source": CFG.diff_source,
    }
    fe = summary["filter_error"]
    columns = [c for c in result.filter_errors.columns if c != "lift_id"]
    assert set(fe) == {"n_lifts_with_truth"} | {
        f"{c}_{stat}" for c in columns for stat in ("median", "max", "p95")
    }
    assert fe["n_lifts_with_truth"] == 3
    for c in columns:
        values = np.sort(result.filter_errors[c].to_numpy())
        assert fe[f"{c}_median"] == pytest.approx(values[1])
        assert fe[f"{c}_max"] == pytest.approx(values[2])
        # linear interpolation at rank 0.95·2 = 1.9 between the 2nd and 3rd values
        assert fe[f"{c}_p95"] == pytest.approx(values[1] + 0.9 * (values[2] - values[1]))


def test_summary_without_truth_has_no_filter_error(tmp_path: Path, robot):
    make_log(tmp_path / "raw", "lift_0", seed=3)
    for name in ("truth.json", "truth.npz"):
        (tmp_path / "raw" / "lift_0" / name).unlink()
    summary = summarise(ingest_directories([tmp_path / "raw"], robot, CFG), CFG)
    assert "filter_error" not in summary
    assert summary["rejected_by_kind"] == {}
    assert summary["n_accepted"] == 1


def test_unexpected_errors_do_not_stop_the_batch(tmp_path: Path, robot, monkeypatch):
    import gompst.data.ingest as ingest_module

    make_log(tmp_path / "raw", "lift_a", seed=1)
    make_log(tmp_path / "raw", "lift_b", seed=2)
    real = ingest_module.ingest_lift

    def flaky(raw, robot_, cfg):
        if raw.meta.lift_id == "lift_a":
            raise RuntimeError("simulated bug")
        return real(raw, robot_, cfg)

    monkeypatch.setattr(ingest_module, "ingest_lift", flaky)
    result = ingest_directories([tmp_path / "raw"], robot, CFG)
    assert result.lifts["lift_id"].tolist() == ["lift_b"]
    assert result.rejected["kind"].tolist() == ["unexpected_error"]
    assert "RuntimeError: simulated bug" in result.rejected["reason"].item()
    row = result.rejected.iloc[0]
    assert (row["lift"], row["file"], row["field"]) == ("lift_a", "-", "-")
    assert row["reason"] == f"{tmp_path / 'raw' / 'lift_a'}: unexpected RuntimeError: simulated bug"


def test_duplicate_lift_ids_across_roots(tmp_path: Path, robot):
    make_log(tmp_path / "a", "lift_7", seed=1)
    make_log(tmp_path / "b", "lift_7", seed=2)
    result = ingest_directories([tmp_path / "a", tmp_path / "b"], robot, CFG)
    assert result.n_accepted == 1
    assert result.rejected["kind"].tolist() == ["lift_id_mismatch"]
    row = result.rejected.iloc[0]
    assert (row["lift"], row["file"], row["field"]) == ("lift_7", META_FILE, "lift_id")
    assert row["reason"] == (
        f"{tmp_path / 'b' / 'lift_7' / META_FILE}: lift_id: lift id 'lift_7' already ingested "
        f"from {tmp_path / 'a' / 'lift_7'}"
    )


def test_other_robot_is_rejected(tmp_path: Path, robot):
    d = make_log(tmp_path / "raw", "lift_1", seed=1)
    meta = json.loads((d / META_FILE).read_text())
    meta["robot"] = "ur10"
    (d / META_FILE).write_text(json.dumps(meta))
    result = ingest_directories([tmp_path / "raw"], robot, CFG)
    assert result.n_accepted == 0
    assert "ur10" in result.rejected["reason"].item()
    row = result.rejected.iloc[0]
    assert (row["file"], row["field"], row["kind"]) == (META_FILE, "robot", "bad_meta")


def test_alignment_and_time_base(tmp_path: Path, robot, template: Path):
    result = ingest_directories([template.parent], robot, CFG)
    s = result.samples
    assert np.allclose(np.diff(s["t_s"]), 0.008)
    assert s["t_s"].iloc[0] == pytest.approx(-0.2)
    # pressure interpolated on the joint clock stays within the raw samples' hull
    raw_p = pd.read_csv(template / PRESSURE_FILE)
    assert s["p_kpa"].min() >= raw_p["p_kpa"].min() - 1e-9
    assert s["p_kpa"].max() <= raw_p["p_kpa"].max() + 1e-9
    assert len(result.pressure) == len(raw_p)
    # before the motion the tool is at rest: s equals R^T(-g), |s| = 9.81
    rest = s[s["t_s"] < -0.05][["s_x", "s_y", "s_z"]].to_numpy()
    np.testing.assert_allclose(np.linalg.norm(rest, axis=1), 9.81, atol=1e-6)


def test_jittered_recorder_is_resampled(tmp_path: Path, robot, template: Path):
    d = tmp_path / "raw" / "lift_good"
    shutil.copytree(template, d)
    j = pd.read_csv(d / JOINTS_FILE)
    rng = np.random.default_rng(4)
    j["timestamp"] = j["timestamp"] + rng.uniform(-5e-4, 5e-4, len(j))
    j.to_csv(d / JOINTS_FILE, index=False)
    result = ingest_directories([tmp_path / "raw"], robot, CFG)
    assert result.n_accepted == 1
    assert np.allclose(np.diff(result.samples["t_s"]), np.median(np.diff(j["timestamp"])))


@pytest.mark.parametrize("source", ["q", "qd"])
def test_savgol_error_on_smooth_motion(robot, source):
    """On a smooth jerk-continuous motion, SG differentiation error is far below the signal."""
    t = np.arange(0.0, 1.5, 0.008)
    # quintic (minimum-jerk) rest-to-rest motion: continuous acceleration
    tau = np.clip(t / 1.2, 0, 1)
    shape = np.array([0.2, 0.6, -0.8, 0.3, 0.1, 0.05])
    pos = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    vel = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / 1.2
    acc = (60 * tau - 180 * tau**2 + 120 * tau**3) / 1.2**2
    q = HOME_Q + pos[:, None] * shape
    qd = vel[:, None] * shape
    qdd_true = acc[:, None] * shape
    cfg = dataclasses.replace(INGEST, savgol_window=9, savgol_polyorder=3, diff_source=source)
    qd_est, qdd_est = estimate_derivatives(q, qd, 0.008, cfg)
    err = np.sqrt(np.mean((qdd_est - qdd_true) ** 2))
    assert err < 0.01 * np.sqrt(np.mean(qdd_true**2))
    np.testing.assert_allclose(qd_est, qd, atol=1e-3)
    s_est = specific_force(robot, q, qd_est, qdd_est)
    s_true = specific_force(robot, q, qd, qdd_true)
    assert np.max(np.linalg.norm(s_est - s_true, axis=1)) < 0.05


def test_filter_sweep_reports_each_setting_on_the_logs_with_truth(tmp_path: Path, robot):
    """One entry per Savitzky–Golay setting, each the statistics of that setting's own
    per-lift errors: the sweep must apply the setting (not the base config's) and aggregate the
    right columns. A root without truth gives no entry."""
    for i, t_fail in enumerate((None, 0.5, None, 0.8)):
        # motions of different length: the lifts' errors differ, so median and p95 differ
        make_log(tmp_path / "raw", f"lift_{i}", seed=20 + i, t_fail=t_fail, duration=1.0 - 0.1 * i)
    settings = (("qd", 5, 3), ("q", 9, 3), ("q", 15, 2))  # CFG's polyorder is 3
    out = filter_sweep([tmp_path / "raw"], robot, CFG, settings)
    assert [(e["diff_source"], e["window"], e["polyorder"]) for e in out] == list(settings)
    for entry, (source, window, order) in zip(out, settings, strict=True):
        cfg = dataclasses.replace(
            CFG, diff_source=source, savgol_window=window, savgol_polyorder=order
        )
        err = ingest_directories([tmp_path / "raw"], robot, cfg).filter_errors
        assert entry == {
            "diff_source": source,
            "window": window,
            "polyorder": order,
            "lifts": 4,
            "s_rms_median_m_s2": float(np.median(err["s_rms_m_s2"])),
            "s_rms_p95_m_s2": float(np.percentile(err["s_rms_m_s2"], 95)),
            "s_peak_err_median_m_s2": float(np.median(err["s_peak_err_m_s2"])),
            "s_true_motion_rms_median_m_s2": float(np.median(err["s_true_motion_rms_m_s2"])),
        }
        assert entry["s_rms_p95_m_s2"] > entry["s_rms_median_m_s2"] > 0.0
        assert len(set(err["s_rms_m_s2"])) == 4
    # the settings differ, so do their errors (a sweep that ignored them would repeat one)
    assert len({e["s_rms_median_m_s2"] for e in out}) == 3
    # the true motion's size hardly depends on the filter (it is evaluated on the filtered q)
    true_rms = [e["s_true_motion_rms_median_m_s2"] for e in out]
    assert max(true_rms) == pytest.approx(min(true_rms), rel=1e-4)

    bare = tmp_path / "no_truth"
    shutil.copytree(tmp_path / "raw" / "lift_0", bare / "lift_0")
    for name in ("truth.json", "truth.npz"):
        (bare / "lift_0" / name).unlink()
    assert filter_sweep([bare], robot, CFG, settings) == []


def test_filter_error_is_measured_against_truth(tmp_path: Path, robot):
    make_log(tmp_path / "raw", "lift_1", seed=1)
    result = ingest_directories([tmp_path / "raw"], robot, CFG)
    summary = summarise(result, CFG)
    fe = summary["filter_error"]
    assert fe["n_lifts_with_truth"] == 1
    # the synthetic motion has acceleration steps at start and end (a cosine blend), so the
    # peak error is there; the RMS stays a small fraction of the motion's specific force
    assert fe["s_rms_m_s2_median"] < 0.15 * fe["s_true_motion_rms_m_s2_median"]
    _, _, qdd = joint_motion(np.arange(-0.2, 1.6, 0.008))
    assert fe["qdd_true_rms_rad_s2_median"] == pytest.approx(
        np.sqrt(np.mean(np.sum(qdd**2, axis=1))), rel=1e-6
    )


# ---------------------------------------------------------------- property test: corrupted logs


def _rows(path: Path) -> list[str]:
    return path.read_text().split("\n")


def _set(path: Path, row: int, col: str, value: str) -> None:
    lines = _rows(path)
    header = lines[0].split(",")
    fields = lines[row + 1].split(",")
    fields[header.index(col)] = value
    lines[row + 1] = ",".join(fields)
    path.write_text("\n".join(lines))


def _n_rows(path: Path) -> int:
    return len(_rows(path)) - 2  # header + final empty string


CORRUPTION_KINDS = (
    "delete_file",
    "drop_column",
    "non_numeric",
    "nan",
    "swap_rows",
    "duplicate_time",
    "truncate_bytes",
    "truncate_rows",
    "pressure_range",
    "joint_range",
    "lift_id",
    "schema_version",
    "meta_key_missing",
    "meta_garbage",
)


@st.composite
def corruption(draw, kind: str):
    """A function(folder) applying a corruption of family ``kind`` that makes a lift unusable."""
    which = draw(st.sampled_from([JOINTS_FILE, PRESSURE_FILE]))
    frac = draw(st.floats(0.0, 1.0))
    cols = list(JOINT_COLUMNS) if which == JOINTS_FILE else ["timestamp", "p_kpa"]
    col = draw(st.sampled_from(cols))
    junk = draw(st.sampled_from(["abc", "1.0.0", "--1", "0x1g", "1,5", "?", "1e", "inf5"]))
    nan = draw(st.sampled_from(["nan", "NaN", "inf", "-inf", ""]))
    p_bad = draw(st.one_of(st.floats(-200.0, 0.99), st.floats(172.5, 1e6)))
    joint = draw(st.integers(0, 5))
    q_bad = draw(st.floats(6.3, 100.0)) * draw(st.sampled_from([-1.0, 1.0]))
    qd_bad = draw(st.floats(3.5, 50.0)) * draw(st.sampled_from([-1.0, 1.0]))
    version = draw(st.integers(-5, 50).filter(lambda v: v != 1))
    meta_key = draw(
        st.sampled_from(["lift_id", "source", "mass_kg", "a_max", "j_max", "started_at", "seed"])
    )

    def apply(d: Path) -> None:
        path = d / which
        n = _n_rows(path)
        row = min(int(frac * n), n - 1)
        if kind == "delete_file":
            (d / draw_file).unlink()
        elif kind == "drop_column":
            lines = [ln.split(",") for ln in _rows(path)[:-1]]
            j = lines[0].index(col)
            path.write_text("\n".join(",".join(f[:j] + f[j + 1 :]) for f in lines) + "\n")
        elif kind == "non_numeric":
            _set(path, row, col, junk)
        elif kind == "nan":
            _set(path, row, col, nan)
        elif kind == "swap_rows":
            lines = _rows(path)
            a = 1 + min(row, n - 2)
            lines[a], lines[a + 1] = lines[a + 1], lines[a]
            path.write_text("\n".join(lines))
        elif kind == "duplicate_time":
            r = max(row, 1)
            prev = _rows(path)[r].split(",")[0]
            _set(path, r, "timestamp", prev)
        elif kind == "truncate_bytes":
            text = path.read_text()
            cut = max(1, int(frac * (len(text) - 1)))
            while text[cut - 1] == "\n":
                cut -= 1
            path.write_text(text[:cut])
        elif kind == "truncate_rows":
            lines = _rows(path)
            keep = 1 + int(frac * 0.8 * n)  # loses at least 20 % of the rows (> 0.3 s)
            path.write_text("\n".join(lines[:keep]) + "\n")
        elif kind == "pressure_range":
            _set(d / PRESSURE_FILE, row % _n_rows(d / PRESSURE_FILE), "p_kpa", repr(p_bad))
        elif kind == "joint_range":
            jp = d / JOINTS_FILE
            r = row % _n_rows(jp)
            if frac < 0.5:
                _set(jp, r, f"actual_q_{joint}", repr(q_bad))
            else:
                _set(jp, r, f"actual_qd_{joint}", repr(qd_bad))
        else:
            meta = json.loads((d / META_FILE).read_text())
            if kind == "lift_id":
                meta["lift_id"] = "lift_other"
            elif kind == "schema_version":
                meta["schema_version"] = version
            elif kind == "meta_key_missing":
                del meta[meta_key]
            else:
                (d / META_FILE).write_text(json.dumps(meta)[: int(frac * 50)] + "}{")
                return
            (d / META_FILE).write_text(json.dumps(meta))

    draw_file = draw(st.sampled_from([META_FILE, JOINTS_FILE, PRESSURE_FILE]))
    return apply


@pytest.mark.parametrize("kind", CORRUPTION_KINDS)
@settings(
    max_examples=8,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
    derandomize=True,
)
@given(data=st.data())
def test_corrupted_logs_are_never_accepted(template: Path, robot, kind, data):
    apply = data.draw(corruption(kind))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        shutil.copytree(template, root / "lift_good")
        shutil.copytree(template, root / "lift_bad")
        meta = json.loads((root / "lift_bad" / META_FILE).read_text())
        meta["lift_id"] = "lift_bad"
        (root / "lift_bad" / META_FILE).write_text(json.dumps(meta))
        apply(root / "lift_bad")
        result = ingest_directories([root], robot, CFG)  # must not raise
        assert result.lifts["lift_id"].tolist() == ["lift_good"], kind
        assert result.rejected["lift"].tolist() == ["lift_bad"], kind
        reason = result.rejected["reason"].item()
        assert "lift_bad" in reason, reason
        assert result.rejected["kind"].item() != "unexpected_error", reason  # a clear message
        assert result.rejected["file"].item() in (META_FILE, JOINTS_FILE, PRESSURE_FILE, "lift_bad")


# ------------------------------------------------------- the truth comparison, piece by piece


def test_uniform_time_base_spans_the_samples_at_their_median_period():
    t = np.array([0.0, 0.008, 0.0161, 0.024, 0.032, 0.0401])
    grid, dt = uniform_time_base(t)
    assert dt == pytest.approx(0.008)
    np.testing.assert_allclose(grid, 0.008 * np.arange(6))  # up to 0.040 ≤ t[-1], not beyond
    grid, dt = uniform_time_base(np.array([1.0, 1.5, 2.0, 2.4999]))
    assert dt == pytest.approx(0.5)
    np.testing.assert_allclose(grid, [1.0, 1.5, 2.0])  # 2.5 would lie after the last sample


def test_interp_columns_copies_only_identical_grids():
    t = np.linspace(0.0, 1.0, 11)
    values = np.column_stack([1000.0 * t, -t])
    same = _interp_columns(t.copy(), t, values)
    np.testing.assert_array_equal(same, values)
    assert not np.shares_memory(same, values)
    shifted = t + 1e-7  # within a relative 1e-5 of t, but not the same grid
    moved = _interp_columns(shifted, t, values)
    np.testing.assert_allclose(moved[:-1, 0], 1000.0 * shifted[:-1], rtol=0, atol=1e-9)
    assert moved[-1, 0] == 1000.0  # np.interp holds the end value
    # on a robot clock far from zero, 0.1 ms off is another grid (no relative tolerance)
    late = 1000.0 + t
    moved = _interp_columns(late + 1e-4, late, values)
    np.testing.assert_allclose(moved[:-1, 0], 1000.0 * (t[:-1] + 1e-4), rtol=0, atol=1e-6)


def _truth_raw(truth=None, **arrays):
    """A stand-in for a RawLog's truth: ``truth.json`` contents and ``truth.npz`` arrays."""
    return SimpleNamespace(truth=truth, truth_arrays=arrays)


@pytest.fixture(scope="module")
def estimates(robot):
    """A uniform grid, its joint states with random estimation errors, and their s."""
    rng = np.random.default_rng(31)
    t = np.arange(0.0, 0.4, 0.008)
    q, qd, qdd_true = joint_motion(t, duration=0.4)
    qdd = qdd_true + rng.normal(0.0, 0.05, qdd_true.shape)
    s = specific_force(robot, q, qd, qdd)
    return t, q, qd, qdd, qdd_true, s


def test_filter_error_against_true_accelerations_by_hand(robot, estimates):
    t, q, qd, qdd, _, s = estimates
    # truth on its own, finer grid that covers t[5:40] only
    t_true = np.linspace(t[5], t[39], 200)
    _, _, qdd_on_true = joint_motion(t_true, duration=0.4)
    out = _filter_error(_truth_raw(timestamp=t_true, qdd=qdd_on_true), t, q, qd, qdd, s, robot)
    inside = slice(5, 40)
    qdd_ref = np.column_stack([np.interp(t[inside], t_true, qdd_on_true[:, j]) for j in range(6)])
    s_ref = specific_force(robot, q[inside], qd[inside], qdd_ref)
    assert set(out) == {
        "qdd_rms_rad_s2",
        "qdd_true_rms_rad_s2",
        "s_rms_m_s2",
        "s_true_motion_rms_m_s2",
        "s_peak_err_m_s2",
    }
    rms = lambda x: math.sqrt(np.mean(np.sum(x**2, axis=1)))  # noqa: E731
    assert out["qdd_rms_rad_s2"] == pytest.approx(rms(qdd[inside] - qdd_ref))
    assert out["qdd_true_rms_rad_s2"] == pytest.approx(rms(qdd_ref))
    assert out["s_rms_m_s2"] == pytest.approx(rms(s[inside] - s_ref))
    assert out["s_true_motion_rms_m_s2"] == pytest.approx(rms(s_ref - s_ref[0]))
    assert out["s_peak_err_m_s2"] == pytest.approx(
        np.max(np.linalg.norm(s[inside] - s_ref, axis=1))
    )


def test_filter_error_prefers_a_logged_true_specific_force(robot, estimates):
    t, q, qd, qdd, qdd_true, s = estimates
    s_true = s + 0.25  # any logged truth: it is used as given
    out = _filter_error(
        _truth_raw(timestamp=t, qdd=qdd_true, specific_force=s_true), t, q, qd, qdd, s, robot
    )
    assert out["s_rms_m_s2"] == pytest.approx(math.sqrt(3 * 0.25**2))
    assert out["s_peak_err_m_s2"] == pytest.approx(math.sqrt(3) * 0.25)
    # the logged s alone (no qdd) still gives the s errors, not the qdd ones
    only_s = _filter_error(_truth_raw(timestamp=t, specific_force=s_true), t, q, qd, qdd, s, robot)
    assert set(only_s) == {"s_rms_m_s2", "s_true_motion_rms_m_s2", "s_peak_err_m_s2"}
    # a truth array of the wrong shape is ignored, not broadcast
    bad_qdd = _filter_error(
        _truth_raw(timestamp=t, qdd=qdd_true[:, :5], specific_force=s_true[:-1]),
        t,
        q,
        qd,
        qdd,
        s,
        robot,
    )
    assert bad_qdd is None


@pytest.mark.parametrize(
    "arrays",
    [
        {},
        {"qdd": np.zeros((10, 6))},
        {"timestamp": np.zeros((10, 2)), "qdd": np.zeros((10, 6))},
        {"timestamp": np.array([0.1]), "qdd": np.zeros((1, 6))},
        {"timestamp": np.array([0.0, 0.1, 0.1, 0.2]), "qdd": np.zeros((4, 6))},
        {"timestamp": np.array([0.0, 0.2, 0.1]), "qdd": np.zeros((3, 6))},
        # overlaps the grid at one point only
        {"timestamp": np.array([0.39, 0.5]), "qdd": np.zeros((2, 6))},
    ],
)
def test_filter_error_without_usable_truth_is_none(robot, estimates, arrays):
    t, q, qd, qdd, _, s = estimates
    assert _filter_error(_truth_raw(**arrays), t, q, qd, qdd, s, robot) is None
    assert _filter_error(SimpleNamespace(truth_arrays=None), t, q, qd, qdd, s, robot) is None


def test_filter_error_on_a_two_point_overlap(robot, estimates):
    t, q, qd, qdd, _, s = estimates
    t_true = np.array([t[3] - 1e-4, t[4] + 1e-4])
    out = _filter_error(_truth_raw(timestamp=t_true, qdd=np.zeros((2, 6))), t, q, qd, qdd, s, robot)
    assert out["qdd_true_rms_rad_s2"] == 0.0
    assert out["qdd_rms_rad_s2"] == pytest.approx(math.sqrt(np.mean(np.sum(qdd[3:5] ** 2, axis=1))))


def test_summary_statistics_of_a_hand_made_result():
    """Counts, rejections by kind (sorted), the filter, and per error column the median, max and
    95th percentile over lifts: errors 0, 1, …, 20 give 10, 20 and 19 (rank 0.95·20)."""
    errors = pd.DataFrame(
        {"lift_id": [f"l{i}" for i in range(21)], "s_rms_m_s2": np.arange(21.0)[::-1]}
    )
    result = IngestResult(
        samples=pd.DataFrame(),
        pressure=pd.DataFrame(),
        lifts=pd.DataFrame({"lift_id": ["a", "b"]}),
        rejected=pd.DataFrame({"kind": ["gap", "coverage", "gap"]}),
        filter_errors=errors,
    )
    summary = summarise(result, CFG)
    assert summary == {
        "n_accepted": 2,
        "n_rejected": 3,
        "rejected_by_kind": {"coverage": 1, "gap": 2},
        "filter": {
            "type": "savitzky-golay",
            "window_samples": CFG.savgol_window,
            "polyorder": CFG.savgol_polyorder,
            "diff_source": CFG.diff_source,
        },
        "filter_error": {
            "n_lifts_with_truth": 21,
            "s_rms_m_s2_median": 10.0,
            "s_rms_m_s2_max": 20.0,
            "s_rms_m_s2_p95": 19.0,
        },
    }
    assert list(summary["rejected_by_kind"]) == ["coverage", "gap"]
    no_truth = dataclasses.replace(result, filter_errors=errors.iloc[:0])
    assert "filter_error" not in summarise(no_truth, CFG)


# ---------------------------------------------------------------- truth, clocks, tables, options


def test_truth_outcome_separation_and_venting_times_by_hand():
    """Times from the motion start t0 = 10 s. Venting: the first sample at or after the motion
    start where every cup is within 0.5 kPa of the highest cup pressure (101.5: from 101.0 on,
    inclusive); a vented sample before the motion start does not count."""
    t0 = 10.0
    ft = t0 + np.array([-0.25, 0.0, 0.25, 0.5, 0.75])
    cups = np.array(
        [
            [101.5, 101.5],  # vented, but before the motion
            [60.0, 60.0],
            [101.5, 100.5],  # 1 kPa below: not vented
            [101.5, 101.0],  # both within 0.5 kPa of 101.5: vented
            [101.5, 101.5],
        ]
    )
    truth = {"failed": True, "t_fail_s": 10.125}
    failed, t_sep, t_vent = _truth_outcome(
        _truth_raw(truth, fine_timestamp=ft, fine_p_cup_kpa=cups), t0
    )
    assert (failed, t_sep, t_vent) == (True, 0.125, 0.5)
    # one cup as a 1-D trace; an integer separation time
    one = _truth_raw({"failed": True, "t_fail_s": 11}, fine_timestamp=ft, fine_p_cup_kpa=cups[:, 1])
    assert _truth_outcome(one, t0) == (True, 1.0, 0.5)
    # vented exactly at the motion start
    early = cups.copy()
    early[1] = 101.5
    assert _truth_outcome(_truth_raw(truth, fine_timestamp=ft, fine_p_cup_kpa=early), t0)[2] == 0.0


@pytest.mark.parametrize(
    ("truth", "arrays"),
    [
        ({"failed": True, "t_fail_s": 10.125}, {}),  # no arrays
        ({"failed": True, "t_fail_s": 10.125}, {"fine_timestamp": np.arange(3.0)}),
        ({"failed": True, "t_fail_s": 10.125}, {"fine_p_cup_kpa": np.ones((3, 2))}),
        (  # rows that do not match the times
            {"failed": True, "t_fail_s": 10.125},
            {"fine_timestamp": 10.0 + np.arange(3.0), "fine_p_cup_kpa": np.ones((4, 3))},
        ),
        (  # no samples
            {"failed": True, "t_fail_s": 10.125},
            {"fine_timestamp": np.zeros(0), "fine_p_cup_kpa": np.zeros((0, 2))},
        ),
        (  # never vented after the motion start
            {"failed": True, "t_fail_s": 10.125},
            {
                "fine_timestamp": 10.0 + np.array([-0.5, 0.5]),
                "fine_p_cup_kpa": np.array([[101.5, 101.5], [101.5, 60.0]]),
            },
        ),
    ],
)
def test_truth_outcome_without_a_venting_time(truth, arrays):
    failed, t_sep, t_vent = _truth_outcome(_truth_raw(truth, **arrays), 10.0)
    assert (failed, t_sep) == (True, 0.125)
    assert math.isnan(t_vent)


@pytest.mark.parametrize(
    "truth",
    [
        {"failed": False, "t_fail_s": 10.5},  # held: no separation even with a time
        {"failed": True, "t_fail_s": float("nan")},
        {"failed": True, "t_fail_s": "10.5"},
        {"failed": True},
    ],
)
def test_truth_outcome_without_a_separation_time(truth):
    arrays = {
        "fine_timestamp": 10.0 + np.array([0.0, 0.5]),
        "fine_p_cup_kpa": np.array([[60.0, 60.0], [101.5, 101.5]]),
    }
    failed, t_sep, t_vent = _truth_outcome(_truth_raw(truth, **arrays), 10.0)
    assert failed is truth["failed"]
    assert math.isnan(t_sep)
    assert math.isnan(t_vent) if not truth["failed"] else t_vent == 0.5


@pytest.mark.parametrize("truth", [None, {}, {"failed": "yes"}, {"failed": 1}])
def test_truth_outcome_without_truth(truth):
    failed, t_sep, t_vent = _truth_outcome(_truth_raw(truth), 0.0)
    assert failed is None
    assert math.isnan(t_sep)
    assert math.isnan(t_vent)
    failed, t_sep, t_vent = _truth_outcome(SimpleNamespace(truth=truth, truth_arrays=None), 0.0)
    assert failed is None


def _shifted(raw, offset):
    """The same lift recorded on a clock ``offset`` s later."""
    joints = raw.joints.assign(timestamp=raw.joints["timestamp"] + offset)
    pressure = raw.pressure.assign(timestamp=raw.pressure["timestamp"] + offset)
    meta = dataclasses.replace(raw.meta, t_motion_start_s=raw.t_motion_start_s + offset)
    truth = {**raw.truth, "t_fail_s": raw.truth["t_fail_s"] + offset}
    return dataclasses.replace(
        raw, meta=meta, joints=joints, pressure=pressure, truth=truth, truth_arrays=None
    )


def test_ingest_does_not_depend_on_the_log_clock(template: Path, robot):
    """Times are taken from the motion start: a log recorded 1000 s later on the robot's clock
    gives the same samples, pressure trace and separation time."""
    raw = dataclasses.replace(read_raw_log(template), truth_arrays=None)
    assert raw.t_motion_start_s == 0.0
    late = _shifted(raw, 1000.0)
    a, b = ingest_lift(raw, robot, CFG), ingest_lift(late, robot, CFG)
    np.testing.assert_allclose(b.samples["t_s"], a.samples["t_s"], atol=1e-9)
    np.testing.assert_allclose(b.pressure["t_s"], a.pressure["t_s"], atol=1e-9)
    assert a.samples["t_s"].iloc[0] == pytest.approx(-0.2)
    cols = ["q_0", "qdd_3", "s_x", "s_z", "p_kpa"]
    np.testing.assert_allclose(b.samples[cols], a.samples[cols], atol=1e-6)
    assert (
        b.meta["truth_t_fail_s"] == pytest.approx(a.meta["truth_t_fail_s"]) == pytest.approx(0.55)
    )
    assert b.meta["duration_s"] == pytest.approx(a.meta["duration_s"])


def test_the_lift_row_and_the_assembled_tables(tmp_path: Path, robot):
    """The lift row: sample count, span of the joint clock, its period, the truth columns; the
    assembled tables have a fresh 0…n−1 index and typed seed (Int64) and truth (boolean)
    columns."""
    make_log(tmp_path / "raw", "lift_a", seed=1, t_fail=0.5)
    make_log(tmp_path / "raw", "lift_b", seed=2)
    result = ingest_directories([tmp_path / "raw"], robot, CFG)
    lifts = result.lifts.set_index("lift_id")
    for lift_id in ("lift_a", "lift_b"):
        t = result.samples.loc[result.samples["lift_id"] == lift_id, "t_s"]
        assert lifts.loc[lift_id, "n_samples"] == len(t)
        assert lifts.loc[lift_id, "duration_s"] == pytest.approx(t.iloc[-1] - t.iloc[0])
        assert lifts.loc[lift_id, "joint_period_s"] == pytest.approx(0.008)
    assert lifts.loc["lift_a", "truth_t_fail_s"] == pytest.approx(0.5)
    assert "truth_t_vent_s" in result.lifts.columns
    assert str(result.lifts["seed"].dtype) == "Int64"
    assert str(result.lifts["truth_failed"].dtype) == "boolean"
    for frame in (result.samples, result.pressure):
        assert frame.index.equals(pd.RangeIndex(len(frame)))


def test_an_empty_batch_has_typed_empty_tables(tmp_path: Path, robot):
    (tmp_path / "raw" / "not_a_lift").mkdir(parents=True)
    result = ingest_directories([tmp_path / "raw"], robot, CFG)
    assert (result.n_accepted, result.n_rejected) == (0, 1)
    samples, pressure, lifts = result.samples, result.pressure, result.lifts
    assert list(samples.columns[:2]) == ["lift_id", "t_s"]
    assert samples.columns[-1] == "p_kpa"
    assert list(samples.columns[2:8]) == [f"q_{j}" for j in range(6)]
    assert pd.api.types.is_string_dtype(samples["lift_id"])
    assert all(samples[c].dtype == float for c in samples.columns[1:])
    assert list(pressure.columns) == ["lift_id", "t_s", "p_kpa"]
    assert pressure["p_kpa"].dtype == float
    assert pd.api.types.is_string_dtype(pressure["lift_id"])
    for column in ("lift_id", "n_samples", "duration_s", "joint_period_s", "truth_failed"):
        assert column in lifts.columns
    assert "truth_t_fail_s" in lifts.columns
    assert len(samples) == len(pressure) == len(lifts) == 0


def test_a_lift_too_short_to_differentiate_is_rejected_naming_the_file(template: Path, robot):
    raw = read_raw_log(template)
    window = CFG.savgol_window
    short = dataclasses.replace(raw, joints=raw.joints.iloc[: window - 1].reset_index(drop=True))
    with pytest.raises(LogFormatError) as info:
        ingest_lift(short, robot, CFG)
    err = info.value
    assert (Path(err.file), err.field, err.kind) == (
        template / JOINTS_FILE,
        "timestamp",
        "truncated",
    )
    assert err.reason == (
        f"truncated: {window - 1} joint samples, need at least {window} to differentiate"
    )
    exact = dataclasses.replace(raw, joints=raw.joints.iloc[:window].reset_index(drop=True))
    assert len(ingest_lift(exact, robot, CFG).samples) == window


@pytest.mark.not_per_mutant  # a drawn bar deadlocks mutmut's forked workers on tqdm's lock
def test_progress_is_shown_only_when_asked(tmp_path: Path, robot, capsys):
    make_log(tmp_path / "raw", "lift_a", seed=1)
    ingest_directories([tmp_path / "raw"], robot, CFG)
    assert capsys.readouterr().err == ""
    ingest_directories([tmp_path / "raw"], robot, CFG, progress=True)
    assert "ingest" in capsys.readouterr().err


def test_the_batch_passes_its_limits_and_tolerances_to_the_reader(tmp_path: Path, robot):
    """Explicit joint limits and the configured gap tolerance reach every lift's validation;
    without limits, the robot's own apply."""
    make_log(tmp_path / "raw", "lift_a", seed=1)
    assert ingest_directories([tmp_path / "raw"], robot, CFG).n_accepted == 1
    tight = JointLimits(np.full(6, -0.1), np.full(6, 0.1), np.full(6, 10.0))
    result = ingest_directories([tmp_path / "raw"], robot, CFG, limits=tight)
    assert result.n_accepted == 0
    assert result.rejected["kind"].item() == "out_of_range"
    strict = dataclasses.replace(CFG, joint_max_gap_s=0.004)  # below the 8 ms period
    result = ingest_directories([tmp_path / "raw"], robot, strict)
    assert (result.n_accepted, result.rejected["kind"].item()) == (0, "truncated")
    assert "0.0080 s gap" in result.rejected["reason"].item()


@pytest.mark.parametrize("source", ["q", "qd"])
@pytest.mark.parametrize("n", [3, 4, 5, 8, 9, 40])
def test_derivatives_of_a_short_lift_use_the_largest_odd_window_that_fits(source, n):
    """Against scipy's Savitzky–Golay filter called with the expected window and order: the
    configured window (or the largest odd one ≤ n), the order capped one below it, edges fitted
    (``mode='interp'``); q is differentiated twice, qd once."""
    rng = np.random.default_rng(n)
    q, qd = rng.standard_normal((n, 6)), rng.standard_normal((n, 6))
    cfg = dataclasses.replace(CFG, diff_source=source, savgol_window=11, savgol_polyorder=4)
    window = min(11, n if n % 2 else n - 1)
    order = min(4, window - 1)
    qd_est, qdd_est = estimate_derivatives(q, qd, 0.008, cfg)
    expect_qd = savgol_filter(qd, window, order, deriv=0, axis=0, mode="interp")
    if source == "q":
        expect_qdd = savgol_filter(q, window, order, deriv=2, delta=0.008, axis=0, mode="interp")
    else:
        expect_qdd = savgol_filter(qd, window, order, deriv=1, delta=0.008, axis=0, mode="interp")
    np.testing.assert_array_equal(qd_est, expect_qd)
    np.testing.assert_array_equal(qdd_est, expect_qdd)


@pytest.mark.parametrize(("source", "n"), [("q", 2), ("qd", 2), ("q", 1)])
def test_derivatives_need_a_window_of_three(source, n):
    cfg = dataclasses.replace(CFG, diff_source=source)
    message = f"too few samples ({n}) to differentiate with a Savitzky–Golay filter"
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        estimate_derivatives(np.zeros((n, 6)), np.zeros((n, 6)), 0.008, cfg)


def test_a_first_derivative_order_of_one_is_enough_for_speeds():
    """diff_source 'qd' needs order ≥ 1 (a line), 'q' order ≥ 2 (a parabola): with window 3 and
    polyorder 1, speeds are differentiated, positions are refused by the config."""
    cfg = dataclasses.replace(CFG, diff_source="qd", savgol_window=3, savgol_polyorder=1)
    t = 0.008 * np.arange(10)
    qd = np.tile(2.0 * t[:, None], (1, 6))  # constant acceleration 2 rad/s²
    _, qdd = estimate_derivatives(np.zeros((10, 6)), qd, 0.008, cfg)
    np.testing.assert_allclose(qdd, 2.0, atol=1e-9)


def test_a_malformed_truth_file_never_rejects_the_lift(template: Path, robot, caplog):
    """truth.npz arrays that are not numbers: the lift is ingested without truth or filter
    error, and a warning names the folder."""
    raw = read_raw_log(template)
    bad = {k: np.array(["x"] * 3) for k in ("timestamp", "fine_timestamp", "fine_p_cup_kpa")}
    lift = ingest_lift(
        dataclasses.replace(raw, truth_arrays={**raw.truth_arrays, **bad}), robot, CFG
    )
    assert lift.filter_error is None
    assert lift.meta["truth_failed"] is None
    assert math.isnan(lift.meta["truth_t_fail_s"])
    assert math.isnan(lift.meta["truth_t_vent_s"])
    assert len(lift.samples) > 0
    assert str(template) in caplog.text


def test_the_pressure_tolerances_reach_the_reader(tmp_path: Path, robot):
    make_log(tmp_path / "raw", "lift_a", seed=1)
    for override in ({"pressure_max_gap_s": 0.001}, {"coverage_tol_s": 1e-6}):
        result = ingest_directories([tmp_path / "raw"], robot, dataclasses.replace(CFG, **override))
        assert result.n_accepted == 0, override
        assert result.n_rejected == 1, override
