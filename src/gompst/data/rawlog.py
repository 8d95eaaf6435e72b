"""Raw-log schema: one folder per lift, as a hardware recorder (UR RTDE + pressure sensor) writes.

A raw-log folder ``<lift_id>/`` holds

``meta.json``
    :class:`RawLogMeta`: ``schema_version`` (int, known: :data:`SCHEMA_VERSIONS`), ``source``
    (``"cell"`` | ``"hardware"``), ``lift_id`` (must equal the folder name), ``mass_kg`` [kg],
    ``grasp_angle_deg`` [deg, 0 = top-down, 90 = suction normal perpendicular to gravity],
    ``a_max`` [m/s²] and ``j_max`` [m/s³] (the Ruckig limits of the straight-line lift along its
    path), ``robot``, ``gripper`` (names), ``seed`` (int, required for the cell, null on hardware),
    ``started_at`` (ISO 8601), optional ``t_motion_start_s`` (the log-clock time at which the
    commanded motion starts; default: the first joint sample) and optional ``extra`` (a mapping).
``joints.csv``
    The columns of a UR RTDE recording: ``timestamp`` [s], ``actual_q_0..5`` [rad],
    ``actual_qd_0..5`` [rad/s], at 125 Hz. Space- or comma-separated (detected from the header);
    any extra column (``target_q_*``, ``actual_current_*``, …) is ignored; ``#`` lines are comments.
``pressure.csv``
    ``timestamp`` [s] (same clock as the joints, not sample-aligned), ``p_kpa`` absolute [kPa], at
    ~167 Hz (Adafruit MPRLS, range 0–172.4 kPa).
``truth.json`` / ``truth.npz`` (virtual cell only, optional)
    The cell's ground truth; ingestion never uses it (hardware has none), the tests do; an
    unreadable one is ignored with a warning, it never rejects a lift. Suggested
    keys: ``truth.json``: ``failed`` (bool), ``t_fail_s`` (true separation time, log clock, or
    null); ``truth.npz``: ``timestamp`` (N,), ``qdd`` (N, 6) true joint accelerations [rad/s²],
    ``specific_force`` (N, 3) true tool specific force [m/s², tool frame], ``p_manifold_kpa`` (N,).

Every problem found by :func:`read_raw_log` raises :class:`LogFormatError` naming the file, the
field and the reason; its ``kind`` tells which family of problem it is (see :data:`ERROR_KINDS`).
Numbers are read strictly (ASCII decimal: no ``0_5``, no non-ASCII digits, which Python and
numpy would both accept); a UTF-8 byte-order mark is stripped; files larger than
:data:`MAX_TABLE_BYTES` are refused before they are read. A column that appears twice in the
header is accepted with a warning when the pipeline does not read it (a real UR RTDE recording
repeats ``target_current_0..5``) and rejected when it does.
"""

from __future__ import annotations

import io
import json
import logging
import math
import zipfile
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from gompst.io import atomic_directory

log = logging.getLogger(__name__)

SCHEMA_VERSIONS = (1,)
CURRENT_SCHEMA_VERSION = 1
SOURCES = ("cell", "hardware")
N_JOINTS = 6
JOINT_COLUMNS = (
    "timestamp",
    *(f"actual_q_{i}" for i in range(N_JOINTS)),
    *(f"actual_qd_{i}" for i in range(N_JOINTS)),
)
PRESSURE_COLUMNS = ("timestamp", "p_kpa")
META_FILE = "meta.json"
JOINTS_FILE = "joints.csv"
PRESSURE_FILE = "pressure.csv"
TRUTH_JSON = "truth.json"
TRUTH_NPZ = "truth.npz"

#: Families of problems; each has its own message. ``kind`` of :class:`LogFormatError`.
ERROR_KINDS = (
    "missing_file",
    "missing_column",
    "non_numeric",
    "nan",
    "non_monotonic",
    "duplicate_timestamp",
    "truncated",
    "out_of_range",
    "lift_id_mismatch",
    "schema_version",
    "bad_meta",
    "binary",
    "too_large",
    "no_motion",
    "too_short",
)

#: Physical range of the absolute pressure [kPa] (MPRLS: 0–25 psi; below 1 kPa is impossible).
PRESSURE_RANGE_KPA = (1.0, 172.4)
#: The highest absolute pressure of a lift log is the holding vacuum (held) or the atmosphere
#: (lost), so it is at least this [kPa] (80 % vacuum; suction-cup ejectors reach 60–85 %). A log
#: whose maximum stays below reads like psi (atmosphere = 14.7 psi) or bar (1.0 bar).
PRESSURE_LOG_MAX_FLOOR_KPA = 20.0
#: Size cap of ``joints.csv``/``pressure.csv`` [bytes], checked before reading: a full 125-column
#: RTDE recording of one lift at 500 Hz (e-series) for 60 s is ~45 MB.
MAX_TABLE_BYTES = 128 * 1024 * 1024
#: Size cap of ``truth.npz`` [bytes]; a larger one is ignored (it is never needed).
MAX_TRUTH_BYTES = 256 * 1024 * 1024
#: A lift moves the arm: some joint travels at least this far [rad] (a 0.3 m lift swings the
#: shoulder or elbow by > 0.1 rad; encoder noise is ~1e-4 rad). Below, the robot never moved and
#: nothing can be learned from the log (it would be labelled "held").
MIN_JOINT_TRAVEL_RAD = 0.01
#: The shortest joint log that can hold a lift [s]: the docs ask for ≥ 0.1 s of holding before
#: the motion and ≥ 0.3 s after it; the motion itself takes > 0.1 s at the cell's limits.
MIN_LOG_DURATION_S = 0.3


class LogFormatError(ValueError):
    """A raw-log folder is unusable. Names the file, the field and the reason.

    Attributes: ``file`` (path of the offending file), ``field`` (column or meta key, or ``"-"``),
    ``reason`` (what is wrong, with the row where it applies) and ``kind`` (one of
    :data:`ERROR_KINDS`).
    """

    def __init__(self, file: Path | str, field: str, reason: str, kind: str = "bad_meta"):
        if kind not in ERROR_KINDS:
            raise ValueError(f"unknown LogFormatError kind {kind!r}")
        self.file = str(file)
        self.field = field
        self.reason = reason
        self.kind = kind
        super().__init__(f"{self.file}: {field}: {reason}")


@dataclass(frozen=True)
class JointLimits:
    """Plausibility limits for logged joint values: position [rad] (6,), speed [rad/s] (6,).

    ``qd_tolerance`` is the fraction by which a measured speed may exceed ``qd_max`` (encoder
    noise, controller overshoot) before the log is rejected.
    """

    q_min: tuple[float, ...] = (-2 * math.pi,) * N_JOINTS
    q_max: tuple[float, ...] = (2 * math.pi,) * N_JOINTS
    qd_max: tuple[float, ...] = (math.pi,) * N_JOINTS
    qd_tolerance: float = 0.10

    @classmethod
    def from_robot(cls, robot: Any, qd_tolerance: float = 0.10) -> JointLimits:
        """Limits of a :class:`gompst.robot.model.RobotModel` (``q_min``, ``q_max``, ``qd_max``)."""
        return cls(
            q_min=tuple(float(v) for v in robot.q_min),
            q_max=tuple(float(v) for v in robot.q_max),
            qd_max=tuple(float(v) for v in robot.qd_max),
            qd_tolerance=qd_tolerance,
        )


@dataclass(frozen=True)
class RawLogMeta:
    """Contents of ``meta.json`` (see the module docstring for units and conventions)."""

    lift_id: str
    source: str
    mass_kg: float
    grasp_angle_deg: float
    a_max: float
    j_max: float
    robot: str
    gripper: str
    started_at: str
    seed: int | None = None
    schema_version: int = CURRENT_SCHEMA_VERSION
    t_motion_start_s: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], file: Path | str = META_FILE) -> RawLogMeta:
        """Validate a ``meta.json`` mapping; raises :class:`LogFormatError` naming the key."""
        if not isinstance(data, Mapping):
            raise LogFormatError(file, "-", "expected a JSON object at the top level")
        if "schema_version" not in data:
            raise LogFormatError(file, "schema_version", "missing key", "bad_meta")
        version = data["schema_version"]
        if isinstance(version, bool) or not isinstance(version, int):
            raise LogFormatError(
                file, "schema_version", f"must be an integer, got {version!r}", "schema_version"
            )
        if version not in SCHEMA_VERSIONS:
            raise LogFormatError(
                file,
                "schema_version",
                f"unknown schema version {version} (this gompst reads {list(SCHEMA_VERSIONS)})",
                "schema_version",
            )
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(data) - known)
        if unknown:
            raise LogFormatError(
                file, unknown[0], f"unknown key (put lab-specific keys under 'extra'): {unknown}"
            )

        def need(key: str) -> Any:
            if key not in data or data[key] is None:
                raise LogFormatError(file, key, "missing key")
            return data[key]

        def text(key: str) -> str:
            value = need(key)
            if not isinstance(value, str) or not value.strip():
                raise LogFormatError(file, key, f"must be a non-empty string, got {value!r}")
            return value

        def number(key: str, lo: float, hi: float, lo_open: bool = True) -> float:
            value = need(key)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise LogFormatError(file, key, f"must be a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise LogFormatError(file, key, f"must be finite, got {value!r}", "nan")
            below = value <= lo if lo_open else value < lo
            if below or value > hi:
                bracket = "(" if lo_open else "["
                raise LogFormatError(
                    file, key, f"{value} outside {bracket}{lo}, {hi}]", "out_of_range"
                )
            return value

        lift_id = text("lift_id")
        if "/" in lift_id or "\\" in lift_id or lift_id in {".", ".."}:
            raise LogFormatError(file, "lift_id", f"not a valid folder name: {lift_id!r}")
        source = text("source")
        if source not in SOURCES:
            raise LogFormatError(file, "source", f"must be one of {list(SOURCES)}, got {source!r}")
        seed = data.get("seed")
        if source == "cell" and seed is None:
            raise LogFormatError(file, "seed", "missing key (required when source is 'cell')")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise LogFormatError(file, "seed", f"must be a non-negative integer, got {seed!r}")
        started_at = text("started_at")
        try:
            datetime.fromisoformat(started_at)
        except ValueError:
            raise LogFormatError(
                file, "started_at", f"not an ISO 8601 date-time: {started_at!r}"
            ) from None
        t0 = data.get("t_motion_start_s")
        if t0 is not None:
            if isinstance(t0, bool) or not isinstance(t0, int | float) or not math.isfinite(t0):
                raise LogFormatError(file, "t_motion_start_s", f"must be a number, got {t0!r}")
            t0 = float(t0)
        extra = data.get("extra", {})
        if not isinstance(extra, Mapping):
            raise LogFormatError(file, "extra", f"must be a JSON object, got {extra!r}")
        return cls(
            lift_id=lift_id,
            source=source,
            mass_kg=number("mass_kg", 0.0, 50.0),
            grasp_angle_deg=number("grasp_angle_deg", 0.0, 90.0, lo_open=False),
            a_max=number("a_max", 0.0, 1000.0),
            j_max=number("j_max", 0.0, 1.0e5),
            robot=text("robot"),
            gripper=text("gripper"),
            started_at=started_at,
            seed=seed,
            schema_version=version,
            t_motion_start_s=t0,
            extra=dict(extra),
        )


@dataclass(frozen=True)
class RawLog:
    """One validated lift. ``joints``: DataFrame of :data:`JOINT_COLUMNS` (float64, strictly
    increasing ``timestamp``); ``pressure``: DataFrame of :data:`PRESSURE_COLUMNS`; ``truth`` and
    ``truth_arrays``: the cell's ground truth when present (never used by ingestion);
    ``warnings``: what was accepted but is worth knowing (a duplicated unused column, an
    unreadable truth file), each naming the file."""

    path: Path
    meta: RawLogMeta
    joints: pd.DataFrame
    pressure: pd.DataFrame
    truth: dict[str, Any] | None = None
    truth_arrays: dict[str, np.ndarray] | None = None
    warnings: tuple[str, ...] = ()

    @property
    def t_joint_s(self) -> np.ndarray:
        """(N,) joint-sample times [s], log clock."""
        return self.joints["timestamp"].to_numpy()

    @property
    def q(self) -> np.ndarray:
        """(N, 6) measured joint positions [rad]."""
        return self.joints[[f"actual_q_{i}" for i in range(N_JOINTS)]].to_numpy()

    @property
    def qd(self) -> np.ndarray:
        """(N, 6) measured joint speeds [rad/s]."""
        return self.joints[[f"actual_qd_{i}" for i in range(N_JOINTS)]].to_numpy()

    @property
    def t_pressure_s(self) -> np.ndarray:
        """(M,) pressure-sample times [s], same clock as the joints."""
        return self.pressure["timestamp"].to_numpy()

    @property
    def p_kpa(self) -> np.ndarray:
        """(M,) absolute manifold pressure [kPa]."""
        return self.pressure["p_kpa"].to_numpy()

    @property
    def t_motion_start_s(self) -> float:
        """Log-clock time of the motion start (meta, or the first joint sample)."""
        if self.meta.t_motion_start_s is not None:
            return self.meta.t_motion_start_s
        return float(self.t_joint_s[0])


# ----------------------------------------------------------------------------------------------
# Writing


def _as_frame(table: Any, columns: tuple[str, ...], name: str) -> pd.DataFrame:
    if isinstance(table, pd.DataFrame):
        frame = table
    elif isinstance(table, Mapping):
        frame = pd.DataFrame({k: np.asarray(v) for k, v in table.items()})
    else:
        raise TypeError(f"{name}: expected a DataFrame or a mapping of columns, got {type(table)}")
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise LogFormatError(name, missing[0], f"missing column(s) {missing}", "missing_column")
    return frame


def _format_csv(frame: pd.DataFrame, columns: list[str], formats: dict[str, str]) -> str:
    cols = [frame[c].to_numpy(dtype=float) for c in columns]
    fmts = [formats.get(c, "%.10g") for c in columns]
    lines = [",".join(columns)]
    for row in zip(*cols, strict=True):
        lines.append(",".join(f % v for f, v in zip(fmts, row, strict=True)))
    return "\n".join(lines) + "\n"


def write_raw_log(
    directory: Path | str,
    meta: RawLogMeta,
    joints: pd.DataFrame | Mapping[str, Any],
    pressure: pd.DataFrame | Mapping[str, Any],
    truth: Mapping[str, Any] | None = None,
    truth_arrays: Mapping[str, np.ndarray] | None = None,
    limits: JointLimits | None = None,
) -> Path:
    """Write one lift's raw-log folder atomically and return its path.

    ``directory`` is the folder to create; its name must equal ``meta.lift_id`` (pass
    ``parent / meta.lift_id``). ``joints`` holds at least :data:`JOINT_COLUMNS` (N rows, 125 Hz;
    extra columns are written too, as an RTDE recording would have them) and ``pressure`` holds
    :data:`PRESSURE_COLUMNS` (M rows, ~167 Hz). ``truth``/``truth_arrays`` are the cell's ground
    truth (``truth.json`` / ``truth.npz``). The folder is assembled in a temporary directory,
    validated with :func:`read_raw_log` (so nothing invalid is ever written) and renamed into
    place; an existing folder of the same name is replaced. Output is byte-deterministic.
    """
    directory = Path(directory)
    if directory.name != meta.lift_id:
        raise LogFormatError(
            directory,
            "lift_id",
            f"folder name {directory.name!r} differs from meta lift_id {meta.lift_id!r}",
            "lift_id_mismatch",
        )
    RawLogMeta.from_dict(meta.to_dict())  # validate the metadata before writing anything
    jf = _as_frame(joints, JOINT_COLUMNS, JOINTS_FILE)
    pf = _as_frame(pressure, PRESSURE_COLUMNS, PRESSURE_FILE)
    jcols = list(JOINT_COLUMNS) + [c for c in jf.columns if c not in JOINT_COLUMNS]
    pcols = list(PRESSURE_COLUMNS) + [c for c in pf.columns if c not in PRESSURE_COLUMNS]
    with atomic_directory(directory) as tmp:
        (tmp / META_FILE).write_text(
            json.dumps(meta.to_dict(), indent=2, sort_keys=True) + "\n", encoding="utf-8"
        )
        (tmp / JOINTS_FILE).write_text(
            _format_csv(jf, jcols, {"timestamp": "%.6f"}), encoding="utf-8"
        )
        (tmp / PRESSURE_FILE).write_text(
            _format_csv(pf, pcols, {"timestamp": "%.6f", "p_kpa": "%.4f"}), encoding="utf-8"
        )
        if truth is not None:
            (tmp / TRUTH_JSON).write_text(
                json.dumps(dict(truth), indent=2, sort_keys=True, default=_json_default) + "\n",
                encoding="utf-8",
            )
        if truth_arrays is not None:
            with (tmp / TRUTH_NPZ).open("wb") as fh:
                np.savez(fh, **{k: np.asarray(v) for k, v in truth_arrays.items()})
        read_raw_log(tmp, limits=limits, check_folder_name=False)
    return directory


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj)}")


# ----------------------------------------------------------------------------------------------
# Reading and validation


def _read_table_text(path: Path) -> str:
    from gompst.inputfiles import InputFileError, decode_text, read_bytes_capped

    if not path.exists():
        raise LogFormatError(path, "-", "file is missing", "missing_file")
    try:
        data = read_bytes_capped(path, MAX_TABLE_BYTES)
    except InputFileError as exc:
        kind = "too_large" if "cap" in exc.reason else "missing_file"
        raise LogFormatError(path, "-", exc.reason, kind) from None
    try:
        return decode_text(data, path)
    except InputFileError as exc:
        kind = "binary" if "binary" in exc.reason else "non_numeric"
        raise LogFormatError(path, "-", exc.reason, kind) from None


def _parse_table(
    path: Path, required: tuple[str, ...], warnings: list[str] | None = None
) -> pd.DataFrame:
    """Parse a space- or comma-separated text table; return the required columns as float64.

    Raises :class:`LogFormatError` for a missing, binary or oversized file, a missing or
    duplicated required column, a malformed or truncated row, a value that is not an ASCII decimal
    number or is NaN (naming the row, 1-based line number of the file). A duplicated column the
    pipeline does not read is appended to ``warnings``.
    """
    from gompst.inputfiles import DECIMAL_PATTERN

    text = _read_table_text(path)
    if text and not text.endswith("\n"):
        raise LogFormatError(
            path, "-", "truncated: the last line is incomplete (no final newline)", "truncated"
        )
    lines = [
        (i + 1, line.rstrip("\r"))
        for i, line in enumerate(text.split("\n")[:-1] if text else [])
        if not line.lstrip().startswith("#")
    ]
    while lines and not lines[-1][1].strip():
        lines.pop()
    if not lines:
        raise LogFormatError(path, "-", "truncated: the file is empty (no header)", "truncated")
    header_line = lines[0][1]
    comma = "," in header_line

    def split(line: str) -> list[str]:
        return [f.strip() for f in line.split(",")] if comma else line.split()

    header = split(header_line)
    duplicated = sorted({h for h in header if header.count(h) > 1})
    for name in duplicated:
        if name in required:
            raise LogFormatError(
                path,
                name,
                "column appears twice in the header (it is read: which one holds the data?)",
                "missing_column",
            )
    if duplicated and warnings is not None:
        warnings.append(
            f"{path}: column(s) {duplicated} appear more than once in the header; not read, ignored"
        )
    missing = [c for c in required if c not in header]
    if missing:
        raise LogFormatError(
            path, missing[0], f"missing column(s) {missing} in the header", "missing_column"
        )
    idx = [header.index(c) for c in required]
    rows = lines[1:]
    if len(rows) < 2:
        raise LogFormatError(
            path, "-", f"truncated: {len(rows)} data row(s), need at least 2", "truncated"
        )
    n_fields = len(header)
    cells: list[list[str]] = []
    for lineno, line in rows:
        fields = split(line)
        if len(fields) != n_fields:
            last = lineno == rows[-1][0]
            kind = "truncated" if last and len(fields) < n_fields else "non_numeric"
            what = "truncated: last row" if kind == "truncated" else "malformed row"
            raise LogFormatError(
                path, "-", f"{what} at line {lineno} has {len(fields)} of {n_fields} fields", kind
            )
        cells.append([fields[j] for j in idx])
    # numpy's str->float (like Python's float()) takes '0_5' and non-ASCII digits: check first.
    match = DECIMAL_PATTERN.fullmatch
    for r, row in enumerate(cells):
        for c, cell in enumerate(row):
            if not match(cell):
                kind = "nan" if cell == "" else "non_numeric"
                reason = "empty value" if cell == "" else f"non-numeric value {cell!r}"
                raise LogFormatError(path, required[c], f"{reason} at line {rows[r][0]}", kind)
    values = np.array(cells, dtype=str).astype(np.float64)
    bad = ~np.isfinite(values)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        word = "NaN" if np.isnan(values[r, c]) else "non-finite"
        raise LogFormatError(
            path, required[c], f"{word} value {cells[r][c]!r} at line {rows[r][0]}", "nan"
        )
    return pd.DataFrame(values, columns=list(required))


def _check_time(path: Path, t: np.ndarray) -> None:
    dt = np.diff(t)
    if (dt == 0).any():
        i = int(np.flatnonzero(dt == 0)[0])
        raise LogFormatError(
            path,
            "timestamp",
            f"duplicated timestamp {t[i]:.6f} s at data rows {i + 1} and {i + 2}",
            "duplicate_timestamp",
        )
    if (dt < 0).any():
        i = int(np.flatnonzero(dt < 0)[0])
        raise LogFormatError(
            path,
            "timestamp",
            f"not increasing: {t[i + 1]:.6f} s after {t[i]:.6f} s at data row {i + 2}",
            "non_monotonic",
        )


def _check_gaps(path: Path, t: np.ndarray, max_gap_s: float) -> None:
    dt = np.diff(t)
    if (dt > max_gap_s).any():
        i = int(np.argmax(dt))
        raise LogFormatError(
            path,
            "timestamp",
            f"truncated: {dt[i]:.4f} s gap after {t[i]:.6f} s (more than {max_gap_s:.4f} s; "
            "rows are missing)",
            "truncated",
        )


def read_raw_log(
    directory: Path | str,
    limits: JointLimits | None = None,
    check_folder_name: bool = True,
    joint_max_gap_s: float = 0.030,
    pressure_max_gap_s: float = 0.050,
    coverage_tol_s: float = 0.050,
) -> RawLog:
    """Read and validate one raw-log folder; raise :class:`LogFormatError` on any problem.

    Checks: every file present; ``meta.json`` keys, types, ranges and schema version; the folder
    name equals ``lift_id`` (``check_folder_name``); required columns; numeric, finite values;
    strictly increasing timestamps (duplicates and reversals reported separately); no gap larger
    than ``joint_max_gap_s`` / ``pressure_max_gap_s`` (dropped rows); the pressure stream covers
    the joint stream within ``coverage_tol_s`` at both ends (a stream that stops early is
    truncated); absolute pressure within :data:`PRESSURE_RANGE_KPA`; joint positions and speeds
    within ``limits`` (default :class:`JointLimits`, the UR5's ±2π rad, π rad/s + 10 %).
    """
    directory = Path(directory)
    limits = limits or JointLimits()
    if not directory.is_dir():
        raise LogFormatError(directory, "-", "raw-log folder is missing", "missing_file")
    meta_path = directory / META_FILE
    if not meta_path.exists():
        raise LogFormatError(meta_path, "-", "file is missing", "missing_file")
    meta = RawLogMeta.from_dict(_read_meta_json(meta_path), meta_path)
    if check_folder_name and directory.name != meta.lift_id:
        raise LogFormatError(
            meta_path,
            "lift_id",
            f"lift_id {meta.lift_id!r} does not match the folder name {directory.name!r}",
            "lift_id_mismatch",
        )

    jpath = directory / JOINTS_FILE
    ppath = directory / PRESSURE_FILE
    warnings: list[str] = []
    joints = _parse_table(jpath, JOINT_COLUMNS, warnings)
    pressure = _parse_table(ppath, PRESSURE_COLUMNS, warnings)
    tj = joints["timestamp"].to_numpy()
    tp = pressure["timestamp"].to_numpy()
    _check_time(jpath, tj)
    _check_time(ppath, tp)
    _check_gaps(jpath, tj, joint_max_gap_s)
    _check_gaps(ppath, tp, pressure_max_gap_s)
    if tp[-1] < tj[-1] - coverage_tol_s:
        raise LogFormatError(
            ppath,
            "timestamp",
            f"truncated: pressure stream ends at {tp[-1]:.6f} s, joints run to {tj[-1]:.6f} s",
            "truncated",
        )
    if tj[-1] < tp[-1] - coverage_tol_s:
        raise LogFormatError(
            jpath,
            "timestamp",
            f"truncated: joint stream ends at {tj[-1]:.6f} s, pressure runs to {tp[-1]:.6f} s",
            "truncated",
        )
    if abs(tp[0] - tj[0]) > coverage_tol_s:
        late = (ppath, tp[0]) if tp[0] > tj[0] else (jpath, tj[0])
        raise LogFormatError(
            late[0],
            "timestamp",
            f"truncated: stream starts at {late[1]:.6f} s, the other at "
            f"{min(tp[0], tj[0]):.6f} s (the two streams must share a clock and overlap)",
            "truncated",
        )
    if meta.t_motion_start_s is not None and not tj[0] <= meta.t_motion_start_s <= tj[-1]:
        raise LogFormatError(
            meta_path,
            "t_motion_start_s",
            f"{meta.t_motion_start_s} s outside the joint log [{tj[0]:.6f}, {tj[-1]:.6f}] s",
            "out_of_range",
        )

    _check_pressure(ppath, pressure["p_kpa"].to_numpy())
    q_min = np.asarray(limits.q_min)
    q_max = np.asarray(limits.q_max)
    qd_lim = np.asarray(limits.qd_max) * (1.0 + limits.qd_tolerance)
    for i in range(N_JOINTS):
        q = joints[f"actual_q_{i}"].to_numpy()
        bad = (q < q_min[i]) | (q > q_max[i])
        if bad.any():
            r = int(np.flatnonzero(bad)[0])
            raise LogFormatError(
                jpath,
                f"actual_q_{i}",
                f"{q[r]} rad at data row {r + 1} outside [{q_min[i]:.4f}, {q_max[i]:.4f}] rad",
                "out_of_range",
            )
        qd = joints[f"actual_qd_{i}"].to_numpy()
        bad = np.abs(qd) > qd_lim[i]
        if bad.any():
            r = int(np.flatnonzero(bad)[0])
            raise LogFormatError(
                jpath,
                f"actual_qd_{i}",
                f"{qd[r]} rad/s at data row {r + 1} beyond ±{qd_lim[i]:.4f} rad/s",
                "out_of_range",
            )

    _check_motion(jpath, tj, joints)
    truth, truth_arrays = _read_truth(directory, warnings)
    for message in warnings:
        log.warning("%s", message)
    return RawLog(directory, meta, joints, pressure, truth, truth_arrays, tuple(warnings))


def _read_meta_json(meta_path: Path) -> Any:
    from gompst.inputfiles import InputFileError, load_json_file

    try:
        return load_json_file(meta_path)
    except InputFileError as exc:
        kind = "binary" if "binary" in exc.reason else "bad_meta"
        raise LogFormatError(meta_path, exc.field, exc.reason, kind) from None


def _pressure_unit_hint(p: np.ndarray) -> str:
    """What a pressure trace that is not absolute kPa most likely is, for the message."""
    if np.min(p) < 0:
        return "negative values: a gauge reading? convert with p_abs = p_atm + p_gauge"
    top = float(np.max(p))
    if top <= 2.0:
        return f"highest value {top:g}: this looks like bar (1 bar = 100 kPa)"
    if top <= 30.0:
        return f"highest value {top:g}: this looks like psi (14.7 psi = 101.3 kPa)"
    if 1.0e3 <= top <= 2.0e5 and np.median(p) > 200.0:
        return f"highest value {top:g}: this looks like Pa (1000 Pa = 1 kPa)" + (
            " or hPa/mbar (10 hPa = 1 kPa)" if top < 2.0e3 else ""
        )
    if 172.4 < top < 1.0e3:
        return f"highest value {top:g}: this looks like hPa/mbar (10 hPa = 1 kPa)"
    return "absolute pressure in kPa expected"


def _check_pressure(ppath: Path, p: np.ndarray) -> None:
    """Absolute pressure in kPa: every sample in the sensor's range, and the log's highest value
    (holding vacuum or atmosphere) not below :data:`PRESSURE_LOG_MAX_FLOOR_KPA`; otherwise the
    message names the unit the values look like."""
    lo, hi = PRESSURE_RANGE_KPA
    out = (p < lo) | (p > hi)
    if out.any():
        i = int(np.flatnonzero(out)[0])
        raise LogFormatError(
            ppath,
            "p_kpa",
            f"{p[i]} kPa at data row {i + 1} outside the physical range [{lo}, {hi}] kPa of an "
            f"absolute pressure ({_pressure_unit_hint(p)})",
            "out_of_range",
        )
    if float(np.max(p)) < PRESSURE_LOG_MAX_FLOOR_KPA:
        raise LogFormatError(
            ppath,
            "p_kpa",
            f"the highest pressure of the log is {float(np.max(p)):g} kPa, below "
            f"{PRESSURE_LOG_MAX_FLOOR_KPA:g} kPa: neither a holding vacuum nor the atmosphere "
            f"in absolute kPa ({_pressure_unit_hint(p)})",
            "out_of_range",
        )


def _check_motion(jpath: Path, tj: np.ndarray, joints: pd.DataFrame) -> None:
    """A lift log lasts at least :data:`MIN_LOG_DURATION_S` and some joint travels at least
    :data:`MIN_JOINT_TRAVEL_RAD`; otherwise it holds no lift (it would be labelled "held")."""
    duration = float(tj[-1] - tj[0])
    if duration < MIN_LOG_DURATION_S:
        raise LogFormatError(
            jpath,
            "timestamp",
            f"the joint log lasts {duration:.4f} s, shorter than a lift can be "
            f"({MIN_LOG_DURATION_S} s: holding before, motion, holding after)",
            "too_short",
        )
    q = joints[[f"actual_q_{i}" for i in range(N_JOINTS)]].to_numpy()
    travel = q.max(axis=0) - q.min(axis=0)
    if float(travel.max()) < MIN_JOINT_TRAVEL_RAD:
        raise LogFormatError(
            jpath,
            "actual_q_0..5",
            f"the robot never moves: the largest joint travel is {float(travel.max()):.2e} rad "
            f"(< {MIN_JOINT_TRAVEL_RAD} rad); no lift to learn from",
            "no_motion",
        )


def _read_truth(
    directory: Path, warnings: list[str]
) -> tuple[dict[str, Any] | None, dict[str, np.ndarray] | None]:
    """The cell's ground truth if present and readable; an unreadable file is a warning (the
    pipeline never needs it, so it cannot reject a lift)."""
    from gompst.inputfiles import InputFileError, load_json_file, read_bytes_capped

    truth = None
    truth_arrays = None
    tpath = directory / TRUTH_JSON
    if tpath.exists():
        try:
            value = load_json_file(tpath, allow_nan=True)
            if not isinstance(value, dict):
                raise InputFileError(tpath, "expected a JSON object")
            truth = value
        except InputFileError as exc:
            warnings.append(f"{exc} (ground truth ignored)")
    npath = directory / TRUTH_NPZ
    if npath.exists():
        try:
            data = read_bytes_capped(npath, MAX_TRUTH_BYTES)
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                truth_arrays = {k: npz[k] for k in npz.files}
        except InputFileError as exc:
            warnings.append(f"{exc} (ground truth ignored)")
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
            warnings.append(f"{npath}: unreadable ({type(exc).__name__}: {exc}); ignored")
    return truth, truth_arrays
