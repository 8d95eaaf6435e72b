"""Raw-log writing/reading: round trip, RTDE compatibility, and one clear error per problem."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from datasynth import make_log

from gompst.data.rawlog import (
    JOINTS_FILE,
    META_FILE,
    PRESSURE_FILE,
    LogFormatError,
    RawLogMeta,
    read_raw_log,
    write_raw_log,
)


@pytest.fixture
def log_dir(tmp_path: Path) -> Path:
    return make_log(tmp_path / "raw", "lift_0001", seed=3, t_fail=0.7)


def test_round_trip(log_dir: Path):
    log = read_raw_log(log_dir)
    assert log.meta.lift_id == "lift_0001"
    assert log.meta.source == "cell"
    assert log.q.shape == (log.t_joint_s.size, 6)
    assert log.qd.shape == log.q.shape
    assert np.all(np.diff(log.t_joint_s) > 0)
    assert np.allclose(np.diff(log.t_joint_s), 0.008, atol=1e-6)
    assert 0.9 * 167 < 1.0 / np.median(np.diff(log.t_pressure_s)) < 1.1 * 167
    assert log.truth == {"failed": True, "t_fail_s": 0.7}
    assert log.truth_arrays is not None
    assert log.truth_arrays["qdd"].shape == log.q.shape
    assert log.t_motion_start_s == 0.0


def test_same_input_same_bytes(tmp_path: Path):
    a = make_log(tmp_path / "a", "lift_x", seed=5, t_fail=None)
    b = make_log(tmp_path / "b", "lift_x", seed=5, t_fail=None)
    for name in (META_FILE, JOINTS_FILE, PRESSURE_FILE, "truth.json", "truth.npz"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_rtde_recording_space_separated_with_extra_columns(log_dir: Path):
    """A UR RTDE recording (space-separated, target_q_* and other columns) reads unchanged."""
    log = read_raw_log(log_dir)
    rng = np.random.default_rng(0)
    cols = ["timestamp"]
    cols += [f"target_q_{i}" for i in range(6)]
    cols += [f"actual_q_{i}" for i in range(6)]
    cols += [f"actual_qd_{i}" for i in range(6)]
    cols += [f"actual_current_{i}" for i in range(6)]
    t_offset = 12345.678  # controller uptime clock, not zero-based
    lines = [" ".join(cols)]
    for k in range(log.t_joint_s.size):
        vals = [log.t_joint_s[k] + t_offset]
        vals += list(log.q[k] + 1e-4)
        vals += list(log.q[k])
        vals += list(log.qd[k])
        vals += list(rng.normal(size=6))
        lines.append(" ".join(repr(float(v)) for v in vals))
    (log_dir / JOINTS_FILE).write_text("\n".join(lines) + "\n")
    ptext = "timestamp,p_kpa\n" + "".join(
        f"{t + t_offset:.6f},{p:.3f}\n" for t, p in zip(log.t_pressure_s, log.p_kpa, strict=True)
    )
    (log_dir / PRESSURE_FILE).write_text(ptext)
    meta = json.loads((log_dir / META_FILE).read_text())
    meta.update(source="hardware", seed=None, t_motion_start_s=t_offset)
    (log_dir / META_FILE).write_text(json.dumps(meta))
    again = read_raw_log(log_dir)
    assert list(again.joints.columns)[:13] == [
        "timestamp",
        *(f"actual_q_{i}" for i in range(6)),
        *(f"actual_qd_{i}" for i in range(6)),
    ]
    np.testing.assert_allclose(again.q, log.q, atol=1e-12)
    np.testing.assert_allclose(again.t_joint_s - t_offset, log.t_joint_s, atol=1e-6)
    assert again.meta.source == "hardware"
    assert again.meta.seed is None


def _edit_csv(path: Path, row: int, col: str, value: str) -> None:
    lines = path.read_text().split("\n")
    header = lines[0].split(",")
    fields = lines[row + 1].split(",")
    fields[header.index(col)] = value
    lines[row + 1] = ",".join(fields)
    path.write_text("\n".join(lines))


def _drop_column(path: Path, col: str) -> None:
    lines = [ln.split(",") for ln in path.read_text().split("\n")[:-1]]
    j = lines[0].index(col)
    path.write_text("\n".join(",".join(f[:j] + f[j + 1 :]) for f in lines) + "\n")


def _swap_rows(path: Path, a: int, b: int) -> None:
    lines = path.read_text().split("\n")
    lines[a + 1], lines[b + 1] = lines[b + 1], lines[a + 1]
    path.write_text("\n".join(lines))


def _dup_time(path: Path, row: int) -> None:
    lines = path.read_text().split("\n")
    t_prev = lines[row].split(",")[0]
    fields = lines[row + 1].split(",")
    fields[0] = t_prev
    lines[row + 1] = ",".join(fields)
    path.write_text("\n".join(lines))


def _meta(path: Path, **changes) -> None:
    meta = json.loads((path / META_FILE).read_text())
    meta.update(changes)
    (path / META_FILE).write_text(json.dumps(meta))


CORRUPTIONS = {
    "missing_file": (lambda d: (d / PRESSURE_FILE).unlink(), PRESSURE_FILE, "file is missing"),
    "missing_column": (lambda d: _drop_column(d / JOINTS_FILE, "actual_qd_3"), "actual_qd_3", ""),
    "non_numeric": (
        lambda d: _edit_csv(d / JOINTS_FILE, 40, "actual_q_2", "1.2.3"),
        "actual_q_2",
        "non-numeric value '1.2.3' at line 42",
    ),
    "nan": (lambda d: _edit_csv(d / PRESSURE_FILE, 10, "p_kpa", "nan"), "p_kpa", "NaN"),
    "non_monotonic": (lambda d: _swap_rows(d / JOINTS_FILE, 50, 51), "timestamp", "increasing"),
    "duplicate_timestamp": (lambda d: _dup_time(d / PRESSURE_FILE, 20), "timestamp", "duplicat"),
    "truncated": (
        lambda d: (d / JOINTS_FILE).write_text((d / JOINTS_FILE).read_text()[:-25]),
        JOINTS_FILE,
        "truncated",
    ),
    "out_of_range": (
        lambda d: _edit_csv(d / PRESSURE_FILE, 5, "p_kpa", "-30.0"),
        "p_kpa",
        "physical range",
    ),
    "lift_id_mismatch": (lambda d: _meta(d, lift_id="lift_9999"), "lift_id", "folder name"),
    "schema_version": (lambda d: _meta(d, schema_version=7), "schema_version", "unknown"),
    "bad_meta": (lambda d: _meta(d, mass_kg="heavy"), "mass_kg", "number"),
}


@pytest.mark.parametrize("kind", sorted(CORRUPTIONS))
def test_each_problem_has_its_own_message(log_dir: Path, kind: str):
    corrupt, where, words = CORRUPTIONS[kind]
    corrupt(log_dir)
    with pytest.raises(LogFormatError) as info:
        read_raw_log(log_dir)
    err = info.value
    assert err.kind == kind
    assert where in str(err)
    assert words in str(err)
    assert str(log_dir) in str(err)


def test_joint_out_of_range(log_dir: Path):
    _edit_csv(log_dir / JOINTS_FILE, 3, "actual_qd_1", "9.5")
    with pytest.raises(LogFormatError, match=r"joints\.csv: actual_qd_1: 9\.5 rad/s") as info:
        read_raw_log(log_dir)
    assert info.value.kind == "out_of_range"


def test_stream_stopping_early_is_truncated(log_dir: Path):
    lines = (log_dir / PRESSURE_FILE).read_text().split("\n")
    (log_dir / PRESSURE_FILE).write_text("\n".join(lines[: len(lines) // 2]) + "\n")
    with pytest.raises(LogFormatError, match="pressure stream ends") as info:
        read_raw_log(log_dir)
    assert info.value.kind == "truncated"


def test_missing_rows_in_the_middle_are_a_gap(log_dir: Path):
    lines = (log_dir / JOINTS_FILE).read_text().split("\n")
    del lines[60:70]
    (log_dir / JOINTS_FILE).write_text("\n".join(lines))
    with pytest.raises(LogFormatError, match="gap") as info:
        read_raw_log(log_dir)
    assert info.value.kind == "truncated"


def test_writer_refuses_bad_data(tmp_path: Path, log_dir: Path):
    log = read_raw_log(log_dir)
    joints = log.joints.copy()
    joints.loc[5, "timestamp"] = joints.loc[4, "timestamp"]
    with pytest.raises(LogFormatError, match="duplicated timestamp"):
        write_raw_log(tmp_path / "out" / "lift_0001", log.meta, joints, log.pressure)
    assert not (tmp_path / "out" / "lift_0001").exists()
    with pytest.raises(LogFormatError, match="folder name"):
        write_raw_log(tmp_path / "out" / "other", log.meta, log.joints, log.pressure)
    bad = RawLogMeta(**{**log.meta.to_dict(), "source": "simulator"})
    with pytest.raises(LogFormatError, match="source"):
        write_raw_log(tmp_path / "out" / "lift_0001", bad, log.joints, log.pressure)


def test_cell_logs_need_a_seed(log_dir: Path):
    _meta(log_dir, seed=None)
    with pytest.raises(LogFormatError, match="seed"):
        read_raw_log(log_dir)
    shutil.rmtree(log_dir)


def test_documented_example_meta_is_valid():
    """The hardware meta.json example of docs/raw-log-format.md parses."""
    from gompst.config import REPO_ROOT

    text = (REPO_ROOT / "docs" / "raw-log-format.md").read_text()
    block = text.split("```json\n", 1)[1].split("```", 1)[0]
    meta = RawLogMeta.from_dict(json.loads(block))
    assert meta.source == "hardware"
    assert meta.seed is None
    assert meta.extra["sensor"] == "MPRLS #3"
