"""Synthetic raw logs for the data-pipeline tests (independent of the virtual cell).

A smooth joint motion (sinusoidal-ish vertical lift around the UR5 home pose) sampled at 125 Hz,
and a pressure trace at ~167 Hz with sensor noise and quantisation that, for a failed lift, rises
from the holding vacuum to atmosphere with a first-order lag from a known separation time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gompst.config import compose_params, settings
from gompst.data.ingest import IngestConfig
from gompst.data.label import LossDetector
from gompst.data.rawlog import RawLogMeta, write_raw_log

_COMMITTED = compose_params()
#: the committed ``label.detector`` and ``ingest`` settings (conf/), as the stages build them
DETECTOR = settings(_COMMITTED, "label.detector", LossDetector)
INGEST = settings(_COMMITTED, "ingest", IngestConfig, robot_name="ur5")

HOME_Q = np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])
P_ATM_KPA = 101.325


def joint_motion(t: np.ndarray, amplitude: float = 0.3, duration: float = 1.0):
    """q, qd, qdd (N, 6) of a smooth rest-to-rest motion (cosine blend) of length ``duration``."""
    tau = np.clip(t / duration, 0.0, 1.0)
    shape = np.array([0.2, 1.0, -1.2, 0.3, 0.1, 0.05]) * amplitude
    s = 0.5 - 0.5 * np.cos(np.pi * tau)
    sd = np.where((t >= 0) & (t <= duration), 0.5 * np.pi / duration * np.sin(np.pi * tau), 0.0)
    sdd = np.where(
        (t >= 0) & (t <= duration), 0.5 * (np.pi / duration) ** 2 * np.cos(np.pi * tau), 0.0
    )
    return HOME_Q + s[:, None] * shape, sd[:, None] * shape, sdd[:, None] * shape


def pressure_trace(
    t: np.ndarray,
    rng: np.random.Generator,
    t_fail: float | None,
    hold_kpa: float = 71.0,
    noise_kpa: float = 0.15,
    tau_s: float = 0.015,
) -> np.ndarray:
    """Absolute manifold pressure (M,) [kPa]: holding vacuum, rising after ``t_fail``."""
    p = np.full_like(t, hold_kpa)
    if t_fail is not None:
        after = t >= t_fail
        p[after] = P_ATM_KPA + (hold_kpa - P_ATM_KPA) * np.exp(-(t[after] - t_fail) / tau_s)
    p = p + rng.normal(0.0, noise_kpa, size=t.shape)
    return np.round(p / 0.01) * 0.01


def make_log(
    root: Path,
    lift_id: str,
    seed: int,
    t_fail: float | None = None,
    mass_kg: float = 1.5,
    angle: float = 0.0,
    duration: float = 1.0,
    t_total: float = 1.6,
    t_pre: float = 0.2,
    a_max: float = 5.0,
    j_max: float = 50.0,
) -> Path:
    """Write one synthetic lift log under ``root/lift_id``; returns the folder."""
    rng = np.random.default_rng(seed)
    tj = np.arange(-t_pre, t_total, 0.008)
    q, qd, qdd = joint_motion(tj, duration=duration)
    n_p = int((t_total + t_pre) * 167)
    tp = -t_pre + (np.arange(n_p) + rng.uniform(0, 1)) / 167.0
    tp = tp[tp <= tj[-1]]
    joints = {"timestamp": tj}
    for i in range(6):
        joints[f"actual_q_{i}"] = q[:, i]
    for i in range(6):
        joints[f"actual_qd_{i}"] = qd[:, i]
    meta = RawLogMeta(
        lift_id=lift_id,
        source="cell",
        mass_kg=mass_kg,
        grasp_angle_deg=angle,
        a_max=a_max,
        j_max=j_max,
        robot="ur5",
        gripper="four_cup_30mm",
        started_at="2026-12-15T10:00:00+00:00",
        seed=seed,
        t_motion_start_s=0.0,
    )
    return write_raw_log(
        root / lift_id,
        meta,
        joints,
        {"timestamp": tp, "p_kpa": pressure_trace(tp, rng, t_fail)},
        truth={"failed": t_fail is not None, "t_fail_s": t_fail},
        truth_arrays={"timestamp": tj, "qdd": qdd},
    )


def oracle_threshold(mass_kg: float, angle_deg: float) -> float:
    """A deterministic, monotone failure boundary: fail iff a_max·sqrt(j_max) > threshold."""
    return 400.0 / mass_kg * (1.0 - 0.5 * angle_deg / 90.0)


def oracle_lift(mass, angle, a_max, j_max, seed, raw_root: Path):
    """A picklable stand-in for the cell's lift: writes a synthetic raw log whose pressure fails
    exactly when the oracle says so, then judges it from the logged pressure like collect does."""
    from gompst.data.collect import judge_log
    from gompst.data.rawlog import LogFormatError, read_raw_log

    fails = a_max * np.sqrt(j_max) > oracle_threshold(mass, angle)
    t_fail = 0.4 if fails else None
    log_dir = raw_root / f"m{mass:.3f}_a{angle:05.1f}_am{a_max:.3f}_jm{j_max:.2f}_s{seed}"
    make_log(
        raw_root,
        log_dir.name,
        seed=seed % 100_000,
        t_fail=t_fail,
        mass_kg=mass,
        angle=angle,
        a_max=a_max,
        j_max=j_max,
    )

    class _Result:
        failed = bool(fails)
        t_fail_s = t_fail
        peak_specific_force = a_max

    return judge_log(log_dir, DETECTOR, _Result(), read_raw_log, LogFormatError)
