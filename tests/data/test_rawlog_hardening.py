"""Raw logs read by an adversarial user (issue 20, classes 7 and 8): strict numbers, BOM, binary
content, unit slips, logs without a lift, size caps, truth files that cannot reject a lift, a
missing raw root, and real 125-column RTDE recordings as they are. Randomised cases are seeded."""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path

import numpy as np
import pytest
from datasynth import INGEST, make_log
from rtde_recording import rtde_header, write_rtde_recording

from gompst.data import rawlog
from gompst.data.ingest import IngestInputError, find_lift_folders
from gompst.data.rawlog import (
    JOINTS_FILE,
    META_FILE,
    PRESSURE_FILE,
    TRUTH_JSON,
    TRUTH_NPZ,
    LogFormatError,
    read_raw_log,
)

SEEDS = range(6)


@pytest.fixture(scope="module")
def robot():
    from gompst.config import load_params
    from gompst.robot.model import load_robot_from_params

    return load_robot_from_params(load_params())


@pytest.fixture
def log_dir(tmp_path: Path) -> Path:
    return make_log(tmp_path / "raw", "lift_0001", seed=3, t_fail=0.7)


def _rows(path: Path) -> tuple[list[str], list[list[str]]]:
    lines = path.read_text().split("\n")[:-1]
    return lines[0].split(","), [ln.split(",") for ln in lines[1:]]


def _write_rows(path: Path, header: list[str], rows: list[list[str]]) -> None:
    path.write_text("\n".join([",".join(header), *(",".join(r) for r in rows)]) + "\n")


def _set_cell(path: Path, row: int, col: str, value: str) -> None:
    header, rows = _rows(path)
    rows[row][header.index(col)] = value
    _write_rows(path, header, rows)


def _rejected(folder: Path, **kwargs) -> LogFormatError:
    with pytest.raises(LogFormatError) as info:
        read_raw_log(folder, **kwargs)
    err = info.value
    assert str(folder) in err.file  # the message names the file ...
    return err


# ------------------------------------------------------------------------------ strict numbers
def _non_ascii_digits(text: str, rng: np.random.Generator) -> str:
    """Replace the digits by Arabic-Indic, fullwidth or Devanagari ones (float() reads them)."""
    base = int(rng.choice([0x0660, 0xFF10, 0x0966]))
    return "".join(chr(base + int(c)) if c.isdigit() else c for c in text)


def _underscore(text: str, rng: np.random.Generator) -> str:
    digits = [i for i in range(1, len(text)) if text[i].isdigit() and text[i - 1].isdigit()]
    i = int(rng.choice(digits))
    return text[:i] + "_" + text[i:]


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("mangle", [_non_ascii_digits, _underscore])
def test_numbers_that_python_would_accept_are_refused(log_dir, seed, mangle):
    rng = np.random.default_rng([20, seed])
    file, col = [(JOINTS_FILE, f"actual_q_{seed % 6}"), (PRESSURE_FILE, "p_kpa")][seed % 2]
    header, rows = _rows(log_dir / file)
    row = int(rng.integers(0, len(rows)))
    value = rows[row][header.index(col)]
    if sum(c.isdigit() for c in value) < 2:
        value = "12.25"
    bad = mangle(value, rng)
    float(bad)  # Python (and numpy) would read it silently
    rows[row][header.index(col)] = bad
    _write_rows(log_dir / file, header, rows)
    err = _rejected(log_dir)
    assert err.kind == "non_numeric"
    assert err.field == col
    assert f"line {row + 2}" in err.reason


@pytest.mark.parametrize("seed", SEEDS)
def test_valid_number_spellings_read_the_same(log_dir, seed):
    """Every decimal spelling a recorder writes (exponent, leading '+', leading '.') is read."""
    rng = np.random.default_rng([21, seed])
    before = read_raw_log(log_dir).p_kpa
    header, rows = _rows(log_dir / PRESSURE_FILE)
    j = header.index("p_kpa")
    for r in rng.choice(len(rows), size=20, replace=False):
        v = float(rows[r][j])
        rows[r][j] = str(rng.choice([f"{v:e}", f"+{v!r}", f"{v:.6E}", f" {v!r} "]))
    _write_rows(log_dir / PRESSURE_FILE, header, rows)
    np.testing.assert_allclose(read_raw_log(log_dir).p_kpa, before, rtol=1e-6)


# -------------------------------------------------------------------------- BOM and binary
@pytest.mark.parametrize("name", [JOINTS_FILE, PRESSURE_FILE, META_FILE])
def test_byte_order_mark_is_stripped(log_dir, name):
    before = read_raw_log(log_dir)
    path = log_dir / name
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    after = read_raw_log(log_dir)
    np.testing.assert_array_equal(after.q, before.q)
    np.testing.assert_array_equal(after.p_kpa, before.p_kpa)


@pytest.mark.parametrize("seed", SEEDS)
def test_nul_bytes_are_binary_content_not_a_missing_column(log_dir, seed):
    rng = np.random.default_rng([22, seed])
    name = [JOINTS_FILE, PRESSURE_FILE, META_FILE][seed % 3]
    data = bytearray((log_dir / name).read_bytes())
    for pos in rng.integers(0, len(data), size=int(rng.integers(1, 4))):
        data[int(pos)] = 0
    (log_dir / name).write_bytes(bytes(data))
    err = _rejected(log_dir)
    assert err.kind == "binary"
    assert "binary content" in err.reason
    assert err.file.endswith(name)


# ---------------------------------------------------------------------------- pressure units
UNIT_SLIPS = {
    "psi": (lambda p: p / 6.894757, "psi"),
    "bar": (lambda p: p / 100.0, "bar"),
    "Pa": (lambda p: p * 1000.0, "Pa"),
    "hPa": (lambda p: p * 10.0, "hPa"),
    "gauge": (lambda p: p - 101.325, "gauge"),
}


@pytest.mark.parametrize("seed", SEEDS[:3])
@pytest.mark.parametrize("unit", sorted(UNIT_SLIPS))
def test_pressure_unit_slips_are_rejected_with_the_unit_named(tmp_path, unit, seed):
    rng = np.random.default_rng([23, seed])
    t_fail = None if seed % 2 else float(rng.uniform(0.3, 1.0))
    folder = make_log(tmp_path, f"lift_{unit}", seed=seed, t_fail=t_fail)
    header, rows = _rows(folder / PRESSURE_FILE)
    convert, word = UNIT_SLIPS[unit]
    j = header.index("p_kpa")
    for r in rows:
        r[j] = repr(float(convert(float(r[j]))))
    _write_rows(folder / PRESSURE_FILE, header, rows)
    err = _rejected(folder)
    assert err.kind == "out_of_range"
    assert err.field == "p_kpa"
    assert word in err.reason


# ----------------------------------------------------------------------- logs without a lift
def test_a_robot_that_never_moves_is_not_a_held_lift(log_dir):
    header, rows = _rows(log_dir / JOINTS_FILE)
    first = rows[0]
    rng = np.random.default_rng(24)
    for r in rows:
        for i in range(6):
            noise = rng.normal(0.0, 1e-4)  # encoder noise only
            r[header.index(f"actual_q_{i}")] = repr(
                float(first[header.index(f"actual_q_{i}")]) + noise
            )
            r[header.index(f"actual_qd_{i}")] = repr(float(rng.normal(0.0, 1e-3)))
    _write_rows(log_dir / JOINTS_FILE, header, rows)
    err = _rejected(log_dir)
    assert err.kind == "no_motion"
    assert "never moves" in err.reason


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_a_log_shorter_than_a_lift_is_rejected(log_dir, seed):
    """Both streams cut to the first 0.05..0.28 s: a valid table, but no room for a lift."""
    rng = np.random.default_rng([25, seed])
    keep_s = float(rng.uniform(0.05, 0.28))
    for name in (JOINTS_FILE, PRESSURE_FILE):
        header, rows = _rows(log_dir / name)
        t0 = float(rows[0][0])
        _write_rows(log_dir / name, header, [r for r in rows if float(r[0]) - t0 <= keep_s])
    _meta(log_dir, t_motion_start_s=None)
    err = _rejected(log_dir)
    assert err.kind == "too_short"
    assert err.field == "timestamp"


def _meta(folder: Path, **changes) -> None:
    meta = json.loads((folder / META_FILE).read_text())
    meta.update(changes)
    (folder / META_FILE).write_text(json.dumps(meta))


# --------------------------------------------------------------------------------- size caps
def test_oversized_files_are_refused_before_reading(log_dir, monkeypatch):
    big = log_dir / JOINTS_FILE
    with big.open("r+b") as fh:  # a sparse file: large on stat, nothing to read into memory
        fh.truncate(rawlog.MAX_TABLE_BYTES + 1)
    opened: list[str] = []
    real_open = Path.open

    def spy(self, *args, **kwargs):
        opened.append(self.name)
        return real_open(self, *args, **kwargs)

    monkeypatch.setattr(Path, "open", spy)
    start = time.perf_counter()
    err = _rejected(log_dir)
    assert time.perf_counter() - start < 1.0
    assert err.kind == "too_large"
    assert JOINTS_FILE not in opened


def test_a_fifo_is_not_read(log_dir):
    (log_dir / PRESSURE_FILE).unlink()
    os.mkfifo(log_dir / PRESSURE_FILE)
    err = _rejected(log_dir)  # would block forever if opened
    assert "not a regular file" in err.reason


# ------------------------------------------------------------------------------ truth files
@pytest.mark.parametrize("seed", SEEDS)
def test_a_corrupt_truth_file_never_rejects_a_lift(log_dir, seed, caplog):
    rng = np.random.default_rng([26, seed])
    name = [TRUTH_JSON, TRUTH_NPZ][seed % 2]
    data = bytearray((log_dir / name).read_bytes())
    cut = int(rng.integers(1, len(data)))
    mangled = bytes(data[:cut]) + rng.bytes(int(rng.integers(0, 64)))
    (log_dir / name).write_bytes(mangled)
    with caplog.at_level(logging.WARNING):
        log = read_raw_log(log_dir)
    assert log.meta.lift_id == "lift_0001"
    assert any(name in w and "ignored" in w for w in log.warnings)
    assert name in caplog.text


def test_truth_with_wrong_shapes_does_not_reject_at_ingest(log_dir, robot):
    from gompst.data.ingest import ingest_directories

    np.savez(log_dir / TRUTH_NPZ, timestamp=np.array(["a", "b"]), qdd=np.zeros((3, 2)))
    (log_dir / TRUTH_JSON).write_text(json.dumps({"failed": "maybe", "t_fail_s": "soon"}))
    result = ingest_directories([log_dir.parent], robot, INGEST)
    assert result.n_accepted == 1
    assert result.n_rejected == 0


# -------------------------------------------------------------------------------- metadata
def test_duplicate_keys_in_meta_json_are_an_error(log_dir):
    text = (log_dir / META_FILE).read_text().rstrip().rstrip("}")
    (log_dir / META_FILE).write_text(text + ', "mass_kg": 9.0}\n')
    err = _rejected(log_dir)
    assert err.kind == "bad_meta"
    assert err.field == "mass_kg"
    assert "duplicate" in err.reason


# ------------------------------------------------------------------------------ batch level
def test_missing_raw_root_is_a_clear_error(tmp_path):
    with pytest.raises(IngestInputError, match=r"ingest\.raw_roots.*does not exist"):
        find_lift_folders([tmp_path / "nowhere"])
    (tmp_path / "file").write_text("x")
    with pytest.raises(IngestInputError, match="not a folder"):
        find_lift_folders([tmp_path / "file"])


def test_ingest_stage_exits_2_on_missing_raw_root(tmp_path, caplog):
    import yaml

    from gompst.config import REPO_ROOT

    params = yaml.safe_load((REPO_ROOT / "params.yaml").read_text())
    params["ingest"]["raw_roots"] = [str(tmp_path / "nowhere")]
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(params))
    import importlib.util

    spec = importlib.util.spec_from_file_location("ingest_stage", REPO_ROOT / "stages/ingest.py")
    stage = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(stage)
    with caplog.at_level(logging.ERROR):
        assert stage.main(["--params", str(path)]) == 2
    assert "nowhere" in caplog.text
    assert "does not exist" in caplog.text


# ------------------------------------------------------------ real RTDE recordings (class 8)
def _as_rtde(log_dir: Path, separator: str, header: list[str] | None = None, seed: int = 0):
    log = read_raw_log(log_dir)
    t_offset = 18345.216  # the controller's uptime clock
    written = write_rtde_recording(
        log_dir / JOINTS_FILE,
        log.t_joint_s + t_offset,
        log.q,
        log.qd,
        np.random.default_rng([27, seed]),
        separator,
        header,
    )
    ptext = "timestamp,p_kpa\n" + "".join(
        f"{t + t_offset:.6f},{p:.3f}\n" for t, p in zip(log.t_pressure_s, log.p_kpa, strict=True)
    )
    (log_dir / PRESSURE_FILE).write_text(ptext)
    meta = json.loads((log_dir / META_FILE).read_text())
    meta.update(source="hardware", seed=None, t_motion_start_s=t_offset)
    (log_dir / META_FILE).write_text(json.dumps(meta))
    return log, written


@pytest.mark.parametrize("separator", [" ", ","])
def test_full_rtde_recording_with_a_repeated_unused_column_is_accepted(log_dir, separator):
    before, header = _as_rtde(log_dir, separator)
    assert len(header) == 125
    assert header.count("target_current_0") == 2
    log = read_raw_log(log_dir)
    np.testing.assert_allclose(log.q, before.q, atol=1e-12)
    np.testing.assert_allclose(log.qd, before.qd, atol=1e-12)
    assert len(log.warnings) == 1
    assert "target_current_0" in log.warnings[0]
    assert JOINTS_FILE in log.warnings[0]


@pytest.mark.parametrize("seed", SEEDS)
def test_a_repeated_column_that_is_read_is_still_rejected(log_dir, seed):
    rng = np.random.default_rng([28, seed])
    header = rtde_header()
    read_cols = [h for h in header if h.startswith(("actual_q_", "actual_qd_"))] + ["timestamp"]
    dup = str(rng.choice(read_cols))
    unused = [i for i, h in enumerate(header) if h.startswith("actual_TCP_force")]
    header[int(rng.choice(unused))] = dup
    _as_rtde(log_dir, str(rng.choice([" ", ","])), header, seed)
    err = _rejected(log_dir)
    assert err.kind == "missing_column"
    assert err.field == dup
    assert "twice" in err.reason


def test_rtde_recording_ingests_like_the_original(log_dir, robot):
    from gompst.data.ingest import ingest_directories

    ref = ingest_directories([log_dir.parent], robot, INGEST)
    _as_rtde(log_dir, " ")
    got = ingest_directories([log_dir.parent], robot, INGEST)
    assert got.n_accepted == 1
    np.testing.assert_allclose(
        got.samples[["s_x", "s_y", "s_z"]].to_numpy(),
        ref.samples[["s_x", "s_y", "s_z"]].to_numpy(),
        atol=1e-6,
    )
