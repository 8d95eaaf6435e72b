"""Ingestion: raw-log folders (virtual cell or hardware) → aligned interim tables.

For every lift folder under one or more raw roots, :func:`ingest_directories`

1. validates the folder with :func:`gompst.data.rawlog.read_raw_log` (every file, column, value,
   time stamp, range; the robot name against the configured robot; duplicate lift ids across
   roots). A bad lift goes to the *rejected* table ``(lift, file, reason, kind, field)`` and the
   batch goes on; nothing is dropped silently.
2. puts the 125 Hz joint stream on a uniform time base (the median joint period; identity for a
   UR/cell log, linear interpolation when the recorder jittered) with ``t_s`` measured from the
   motion start (``meta.t_motion_start_s``, default the first sample), and interpolates the
   ~167 Hz pressure stream linearly onto it (``p_kpa``). The raw pressure samples are kept too
   (``pressure.parquet``, same ``t_s`` clock) because the onset detector of
   :mod:`gompst.data.label` works at the sensor's own rate.
3. estimates joint acceleration by smoothed numerical differentiation — a Savitzky–Golay filter
   (``scipy.signal.savgol_filter``, window ``savgol_window`` samples, polynomial order
   ``savgol_polyorder``, ``mode="interp"`` at the ends) applied either as the 2nd derivative of
   ``actual_q`` (``diff_source="q"``) or the 1st derivative of ``actual_qd`` (``"qd"``); the
   joint speed is the equally smoothed ``actual_qd``. The tool's specific force
   ``s = R_toolᵀ(a_tool − g)`` (tool frame, m/s²) follows from
   :func:`gompst.robot.specific_force.specific_force`.
4. when a log carries the virtual cell's ground truth (``truth.npz``: ``qdd`` and/or
   ``specific_force``) it measures the differentiation error (RMS over the lift, m/s²) — a
   diagnostic only; the estimates never use the truth.

Outputs (:func:`write_interim`): ``samples.parquet`` (one row per joint sample: ``lift_id, t_s,
q_0..5, qd_0..5, qdd_0..5, s_x, s_y, s_z, p_kpa``), ``pressure.parquet`` (``lift_id, t_s,
p_kpa``), ``lifts.parquet`` (one row per accepted lift: meta fields, ``n_samples``,
``duration_s``), ``rejected.csv`` and ``summary.json``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.signal import savgol_filter

from gompst.data.rawlog import (
    META_FILE,
    N_JOINTS,
    JointLimits,
    LogFormatError,
    RawLog,
    read_raw_log,
)
from gompst.io import atomic_path, atomic_write_json

log = logging.getLogger(__name__)

REJECTED_COLUMNS = ("lift", "file", "reason", "kind", "field")
Q_COLS = tuple(f"q_{i}" for i in range(N_JOINTS))
QD_COLS = tuple(f"qd_{i}" for i in range(N_JOINTS))
QDD_COLS = tuple(f"qdd_{i}" for i in range(N_JOINTS))
S_COLS = ("s_x", "s_y", "s_z")
LIFT_META_COLUMNS = (
    "lift_id",
    "source",
    "mass_kg",
    "grasp_angle_deg",
    "a_max",
    "j_max",
    "robot",
    "gripper",
    "seed",
    "started_at",
)


@dataclass(frozen=True)
class IngestConfig:
    """Ingestion settings (``conf/ingest``).

    ``savgol_window`` (odd, samples at the joint rate), ``savgol_polyorder`` (< window, ≥ 2 for
    ``diff_source="q"``), ``diff_source`` (``"q"`` or ``"qd"``), ``robot_name`` (logs naming
    another robot are rejected; the ``robot`` group's name, given by the caller), gap and coverage
    tolerances [s] passed to ``read_raw_log``; the nominal ``joint_rate_hz`` / ``pressure_rate_hz``
    and the ``raw_roots`` folders to ingest. Built by ``gompst.config.settings(params, "ingest",
    IngestConfig, robot_name=...)``; raises ``ValueError`` out of range.
    """

    savgol_window: int
    savgol_polyorder: int
    diff_source: str
    robot_name: str
    joint_max_gap_s: float
    pressure_max_gap_s: float
    coverage_tol_s: float
    joint_rate_hz: float
    pressure_rate_hz: float
    raw_roots: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.savgol_window < 3 or self.savgol_window % 2 == 0:
            raise ValueError(f"'savgol_window' must be odd and ≥ 3, got {self.savgol_window}")
        if self.diff_source not in ("q", "qd"):
            raise ValueError(f"'diff_source' must be 'q' or 'qd', got {self.diff_source!r}")
        need = 2 if self.diff_source == "q" else 1
        if not need <= self.savgol_polyorder < self.savgol_window:
            raise ValueError(
                f"'savgol_polyorder' must be in [{need}, {self.savgol_window - 1}] for "
                f"diff_source={self.diff_source!r}, got {self.savgol_polyorder}"
            )
        if not (self.joint_rate_hz > 0 and self.pressure_rate_hz > 0):
            raise ValueError("'joint_rate_hz' and 'pressure_rate_hz' must be > 0")
        for key in ("joint_max_gap_s", "pressure_max_gap_s", "coverage_tol_s"):
            value = getattr(self, key)
            if not (math.isfinite(value) and 0.0 < value <= 10.0):
                raise ValueError(f"'{key}' must be in (0, 10] s, got {value}")


@dataclass(frozen=True)
class IngestedLift:
    """One accepted lift: ``samples`` (N rows, joint time base), ``pressure`` (M raw rows),
    ``meta`` (one row of lift metadata) and ``filter_error`` (RMS errors vs the cell's truth,
    m/s² or rad/s², or ``None`` without truth)."""

    lift_id: str
    samples: pd.DataFrame
    pressure: pd.DataFrame
    meta: dict[str, Any]
    filter_error: dict[str, float] | None


@dataclass(frozen=True)
class IngestResult:
    """All accepted lifts concatenated, plus the rejected table and error diagnostics."""

    samples: pd.DataFrame
    pressure: pd.DataFrame
    lifts: pd.DataFrame
    rejected: pd.DataFrame
    filter_errors: pd.DataFrame

    @property
    def n_accepted(self) -> int:
        return len(self.lifts)

    @property
    def n_rejected(self) -> int:
        return len(self.rejected)


def uniform_time_base(t: np.ndarray) -> tuple[np.ndarray, float]:
    """A uniform grid (N',) over ``t`` at its median period, and that period [s]."""
    dt = float(np.median(np.diff(t)))
    n = int(np.floor((t[-1] - t[0]) / dt + 1e-6)) + 1
    return t[0] + dt * np.arange(n), dt


def _interp_columns(t_new: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    if t_new.shape == t.shape and np.allclose(t_new, t, rtol=0.0, atol=1e-9):
        return values.copy()
    return np.column_stack([np.interp(t_new, t, values[:, j]) for j in range(values.shape[1])])


def estimate_derivatives(
    q: np.ndarray, qd_meas: np.ndarray, dt: float, cfg: IngestConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Smoothed joint speed and acceleration (N, 6) from uniformly sampled q, qd (N, 6) [rad].

    Savitzky–Golay: window ``cfg.savgol_window`` samples (``window·dt`` s), order
    ``cfg.savgol_polyorder``. ``qdd`` is the 2nd derivative of ``q`` or the 1st of ``qd``
    (``cfg.diff_source``). A lift shorter than the window uses the largest odd window that fits.
    """
    n = q.shape[0]
    window = min(cfg.savgol_window, n if n % 2 == 1 else n - 1)
    order = min(cfg.savgol_polyorder, window - 1)
    if window < 3 or order < (2 if cfg.diff_source == "q" else 1):
        raise ValueError(f"too few samples ({n}) to differentiate with a Savitzky–Golay filter")
    qd = savgol_filter(qd_meas, window, order, deriv=0, axis=0, mode="interp")
    if cfg.diff_source == "q":
        qdd = savgol_filter(q, window, order, deriv=2, delta=dt, axis=0, mode="interp")
    else:
        qdd = savgol_filter(qd_meas, window, order, deriv=1, delta=dt, axis=0, mode="interp")
    return qd, qdd


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(x**2, axis=-1))))


def _filter_error(
    raw: RawLog, t_uniform: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, s, robot
) -> dict[str, float] | None:
    """RMS error of the estimates against the cell's truth (``truth.npz``), or ``None``."""
    from gompst.robot.specific_force import specific_force

    arrays = raw.truth_arrays
    if not arrays or "timestamp" not in arrays:
        return None
    t_true = np.asarray(arrays["timestamp"], dtype=float)
    if t_true.ndim != 1 or t_true.size < 2 or np.any(np.diff(t_true) <= 0):
        return None
    inside = (t_uniform >= t_true[0]) & (t_uniform <= t_true[-1])
    if inside.sum() < 2:
        return None
    out: dict[str, float] = {}
    qdd_true = None
    if "qdd" in arrays and np.shape(arrays["qdd"]) == (t_true.size, N_JOINTS):
        qdd_true = _interp_columns(t_uniform[inside], t_true, np.asarray(arrays["qdd"], float))
        out["qdd_rms_rad_s2"] = _rms(qdd[inside] - qdd_true)
        out["qdd_true_rms_rad_s2"] = _rms(qdd_true)
    if "specific_force" in arrays and np.shape(arrays["specific_force"]) == (t_true.size, 3):
        s_true = _interp_columns(
            t_uniform[inside], t_true, np.asarray(arrays["specific_force"], float)
        )
    elif qdd_true is not None:
        s_true = specific_force(robot, q[inside], qd[inside], qdd_true)
    else:
        s_true = None
    if s_true is not None:
        out["s_rms_m_s2"] = _rms(s[inside] - s_true)
        # scale of the motion signal (true s minus its value at rest) for a relative error
        g_free = s_true - s_true[:1]
        out["s_true_motion_rms_m_s2"] = _rms(g_free)
        out["s_peak_err_m_s2"] = float(np.max(np.linalg.norm(s[inside] - s_true, axis=1)))
    return out or None


def _truth_outcome(raw: RawLog, t0: float) -> tuple[bool | None, float, float]:
    """The cell's true outcome, for diagnostics only: (failed, separation time, venting time),
    times from the motion start [s]; (None, nan, nan) without truth.

    ``truth.json``: ``failed``, ``t_fail_s`` (the cell's separation time, log clock). The venting
    time — when every cup is back within 0.5 kPa of its highest (atmospheric) pressure, i.e. the
    suction itself is gone — comes from ``truth.npz`` (``fine_timestamp``, ``fine_p_cup_kpa``
    (S, n_cups)) when present, nan otherwise.
    """
    truth = raw.truth or {}
    failed = truth.get("failed")
    if not isinstance(failed, bool):
        return None, math.nan, math.nan
    t_fail = truth.get("t_fail_s")
    t_sep = math.nan
    if failed and isinstance(t_fail, int | float) and math.isfinite(t_fail):
        t_sep = float(t_fail) - t0
    t_vent = math.nan
    arrays = raw.truth_arrays or {}
    if failed and "fine_timestamp" in arrays and "fine_p_cup_kpa" in arrays:
        ft = np.asarray(arrays["fine_timestamp"], dtype=float) - t0
        pc = np.asarray(arrays["fine_p_cup_kpa"], dtype=float)
        if pc.ndim == 1:
            pc = pc[:, None]
        if pc.shape[0] == ft.size and ft.size:
            vented = np.all(pc >= pc.max() - 0.5, axis=1) & (ft >= 0.0)
            if vented.any():
                t_vent = float(ft[np.argmax(vented)])
    return failed, t_sep, t_vent


def ingest_lift(raw: RawLog, robot: Any, cfg: IngestConfig) -> IngestedLift:
    """Align one validated lift and compute its specific force (see the module docstring).

    Raises :class:`LogFormatError` for problems only visible at this stage (robot mismatch,
    too few samples to differentiate).
    """
    from gompst.robot.specific_force import specific_force

    meta = raw.meta
    if meta.robot != cfg.robot_name:
        raise LogFormatError(
            raw.path / META_FILE,
            "robot",
            f"log recorded on {meta.robot!r}, this pipeline is configured for {cfg.robot_name!r}",
            "bad_meta",
        )
    t_raw = raw.t_joint_s
    t_uniform, dt = uniform_time_base(t_raw)
    q = _interp_columns(t_uniform, t_raw, raw.q)
    qd_meas = _interp_columns(t_uniform, t_raw, raw.qd)
    if q.shape[0] < cfg.savgol_window:
        raise LogFormatError(
            raw.path / "joints.csv",
            "timestamp",
            f"truncated: {q.shape[0]} joint samples, need at least {cfg.savgol_window} "
            "to differentiate",
            "truncated",
        )
    qd, qdd = estimate_derivatives(q, qd_meas, dt, cfg)
    s = specific_force(robot, q, qd, qdd)
    t0 = raw.t_motion_start_s
    p_on_joints = np.interp(t_uniform, raw.t_pressure_s, raw.p_kpa)
    data = {"lift_id": meta.lift_id, "t_s": t_uniform - t0}
    for block, cols in ((q, Q_COLS), (qd, QD_COLS), (qdd, QDD_COLS), (s, S_COLS)):
        for j, c in enumerate(cols):
            data[c] = block[:, j]
    data["p_kpa"] = p_on_joints
    samples = pd.DataFrame(data)
    pressure = pd.DataFrame(
        {"lift_id": meta.lift_id, "t_s": raw.t_pressure_s - t0, "p_kpa": raw.p_kpa}
    )
    row = {k: getattr(meta, k) for k in LIFT_META_COLUMNS}
    row["n_samples"] = len(samples)
    row["duration_s"] = float(t_uniform[-1] - t_uniform[0])
    row["joint_period_s"] = dt
    # Ground truth is a diagnostic: a malformed truth file never rejects the lift.
    try:
        truth_outcome = _truth_outcome(raw, t0)
    except (ValueError, TypeError, IndexError) as exc:
        log.warning("%s: truth.json/npz ignored (%s)", raw.path, exc)
        truth_outcome = (None, math.nan, math.nan)
    try:
        filter_error = _filter_error(raw, t_uniform, q, qd, qdd, s, robot)
    except (ValueError, TypeError, IndexError) as exc:
        log.warning("%s: truth.npz ignored (%s)", raw.path, exc)
        filter_error = None
    row["truth_failed"], row["truth_t_fail_s"], row["truth_t_vent_s"] = truth_outcome
    return IngestedLift(meta.lift_id, samples, pressure, row, filter_error)


class IngestInputError(ValueError):
    """The batch itself cannot be read (a raw root that does not exist); names the root."""


def find_lift_folders(roots: Iterable[Path | str]) -> list[Path]:
    """Every candidate lift folder: the immediate, non-hidden sub-directories of each root
    (sorted). A folder without ``meta.json`` is still a candidate (it will be rejected). Raises
    :class:`IngestInputError` for a root that is missing or not a folder."""
    out: list[Path] = []
    for root in roots:
        root = Path(root)
        if not root.exists():
            raise IngestInputError(
                f"config key 'ingest.raw_roots': the raw-log root {root} does not exist"
            )
        if not root.is_dir():
            raise IngestInputError(
                f"config key 'ingest.raw_roots': the raw-log root {root} is not a folder"
            )
        out += sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    return out


def ingest_directories(
    roots: Sequence[Path | str],
    robot: Any,
    cfg: IngestConfig,
    limits: JointLimits | None = None,
    progress: bool = False,
) -> IngestResult:
    """Ingest every lift folder under ``roots``; one bad lift never stops the others."""
    from tqdm import tqdm

    folders = find_lift_folders(roots)
    limits = limits or JointLimits.from_robot(robot)
    accepted: list[IngestedLift] = []
    rejected: list[dict[str, str]] = []
    seen: dict[str, Path] = {}
    for folder in tqdm(folders, desc="ingest", unit="lift", disable=not progress):
        try:
            raw = read_raw_log(
                folder,
                limits=limits,
                joint_max_gap_s=cfg.joint_max_gap_s,
                pressure_max_gap_s=cfg.pressure_max_gap_s,
                coverage_tol_s=cfg.coverage_tol_s,
            )
            if raw.meta.lift_id in seen:
                raise LogFormatError(
                    folder / META_FILE,
                    "lift_id",
                    f"lift id {raw.meta.lift_id!r} already ingested from {seen[raw.meta.lift_id]}",
                    "lift_id_mismatch",
                )
            lift = ingest_lift(raw, robot, cfg)
        except LogFormatError as err:
            log.warning("rejected %s: %s", folder.name, err)
            rejected.append(
                {
                    "lift": folder.name,
                    "file": Path(err.file).name,
                    "reason": str(err),
                    "kind": err.kind,
                    "field": err.field,
                }
            )
            continue
        except Exception as exc:  # never let one lift stop the batch; keep the cause visible
            log.exception("rejected %s: unexpected error", folder.name)
            rejected.append(
                {
                    "lift": folder.name,
                    "file": "-",
                    "reason": f"{folder}: unexpected {type(exc).__name__}: {exc}",
                    "kind": "unexpected_error",
                    "field": "-",
                }
            )
            continue
        seen[lift.lift_id] = folder
        accepted.append(lift)
    return _assemble(accepted, rejected)


def _assemble(accepted: list[IngestedLift], rejected: list[dict[str, str]]) -> IngestResult:
    sample_cols = ["lift_id", "t_s", *Q_COLS, *QD_COLS, *QDD_COLS, *S_COLS, "p_kpa"]
    if accepted:
        samples = pd.concat([a.samples for a in accepted], ignore_index=True)
        pressure = pd.concat([a.pressure for a in accepted], ignore_index=True)
        lifts = pd.DataFrame([a.meta for a in accepted])
        lifts["seed"] = lifts["seed"].astype("Int64")
        lifts["truth_failed"] = lifts["truth_failed"].astype("boolean")
    else:
        samples = pd.DataFrame({c: pd.Series(dtype=float) for c in sample_cols})
        samples["lift_id"] = samples["lift_id"].astype(str)
        pressure = pd.DataFrame(
            {"lift_id": pd.Series(dtype=str), "t_s": [], "p_kpa": pd.Series(dtype=float)}
        )
        lifts = pd.DataFrame(
            columns=[
                *LIFT_META_COLUMNS,
                "n_samples",
                "duration_s",
                "joint_period_s",
                "truth_failed",
                "truth_t_fail_s",
            ]
        )
    errors = pd.DataFrame(
        [{"lift_id": a.lift_id, **a.filter_error} for a in accepted if a.filter_error]
    )
    rej = pd.DataFrame(rejected, columns=list(REJECTED_COLUMNS))
    return IngestResult(samples, pressure, lifts, rej, errors)


def summarise(result: IngestResult, cfg: IngestConfig) -> dict[str, Any]:
    """JSON-able summary: counts, rejections by kind, filter description and its error."""
    summary: dict[str, Any] = {
        "n_accepted": result.n_accepted,
        "n_rejected": result.n_rejected,
        "rejected_by_kind": {
            str(k): int(v) for k, v in result.rejected["kind"].value_counts().sort_index().items()
        },
        "filter": {
            "type": "savitzky-golay",
            "window_samples": cfg.savgol_window,
            "polyorder": cfg.savgol_polyorder,
            "diff_source": cfg.diff_source,
        },
    }
    if len(result.filter_errors):
        err = result.filter_errors
        summary["filter_error"] = {
            "n_lifts_with_truth": len(err),
            **{
                f"{c}_{stat}": float(getattr(np, fn)(err[c]))
                for c in err.columns
                if c != "lift_id"
                for stat, fn in (("median", "median"), ("max", "max"))
            },
            **{f"{c}_p95": float(np.percentile(err[c], 95)) for c in err.columns if c != "lift_id"},
        }
    return summary


def write_interim(result: IngestResult, out_dir: Path | str, cfg: IngestConfig) -> dict[str, Any]:
    """Write the interim tables atomically under ``out_dir``; return the summary."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, frame in (
        ("samples.parquet", result.samples),
        ("pressure.parquet", result.pressure),
        ("lifts.parquet", result.lifts),
    ):
        with atomic_path(out_dir / name) as tmp:
            frame.to_parquet(tmp, index=False)
    with atomic_path(out_dir / "rejected.csv") as tmp:
        result.rejected.to_csv(tmp, index=False)
    with atomic_path(out_dir / "filter_error.csv") as tmp:
        result.filter_errors.to_csv(tmp, index=False)
    summary = summarise(result, cfg)
    atomic_write_json(out_dir / "summary.json", summary)
    return summary


#: Savitzky–Golay settings compared by :func:`filter_sweep`: (diff_source, window, polyorder).
SWEEP_FILTERS = (
    ("qd", 5, 3),
    ("qd", 7, 3),
    ("qd", 9, 3),
    ("qd", 15, 3),
    ("q", 5, 2),
    ("q", 7, 3),
    ("q", 9, 3),
    ("q", 15, 3),
)


def filter_sweep(
    roots: Sequence[Path | str], robot: Any, base: IngestConfig, filters=SWEEP_FILTERS
) -> list[dict[str, Any]]:
    """Differentiation error (median and 95th percentile over lifts of the RMS and peak error of
    ``s``, m/s²) of each Savitzky–Golay setting on the logs that carry the cell's truth."""
    from dataclasses import replace

    out = []
    for source, window, order in filters:
        cfg = replace(base, diff_source=source, savgol_window=window, savgol_polyorder=order)
        result = ingest_directories(roots, robot, cfg)
        err = result.filter_errors
        if err.empty:
            continue
        out.append(
            {
                "diff_source": source,
                "window": window,
                "polyorder": order,
                "lifts": len(err),
                "s_rms_median_m_s2": float(err["s_rms_m_s2"].median()),
                "s_rms_p95_m_s2": float(np.percentile(err["s_rms_m_s2"], 95)),
                "s_peak_err_median_m_s2": float(err["s_peak_err_m_s2"].median()),
                "s_true_motion_rms_median_m_s2": float(err["s_true_motion_rms_m_s2"].median()),
            }
        )
    return out
