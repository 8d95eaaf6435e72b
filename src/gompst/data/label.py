"""Labeling: suction-loss detection in the pressure trace, h-step windows, split by trajectory.

**Suction-loss rule** (:class:`LossDetector`, applied to the raw ~167 Hz pressure samples of one
lift; absolute pressure ``p`` [kPa], time ``t`` [s] from the motion start):

1. ``p`` is smoothed by a running median of ``median_samples`` samples (removes single-sample
   spikes without delaying a step).
2. The holding level ``p_hold`` is the median over the last ``baseline_s`` before the motion start
   (the grasp is confirmed and the pressure steady there) — or the first ``baseline_s`` of the log
   when it has no pre-motion part; the sensor noise ``σ`` is 1.4826·MAD of those samples. The
   vacuum at rest is ``V0 = p_atm − p_hold``; a log with ``V0 < min_vacuum_kpa`` had no grasp.
3. Suction is **lost** when the log ends in a run of samples, lasting at least ``confirm_s``,
   that have each lost at least ``lost_fraction`` of ``V0`` (``p − p_hold ≥ lost_fraction·V0``).
   It is irreversible: a held grasp always ends at its holding vacuum, so a transient leak that
   recovers is never a failure, whatever its depth.
4. The final lost level ``p_end`` is the median of the last ``confirm_s``; the rise fraction
   ``λ(t) = (p(t) − p_hold) / (p_end − p_hold)`` is 0 while holding and 1 once the suction is
   gone (the ejector keeps pulling through the open cups, so ``p_end`` is a little below
   atmosphere). The loss time is the first upward crossing of ``λ = onset_fraction`` after the
   final lost run begins, linearly interpolated between samples, the level kept at least
   ``k_sigma·σ`` away from both ends so noise can never trigger it. This is the time the window
   labelled 1 ends at.

``onset_fraction = 0.95``: the loss is placed where the pressure has completed 95 % of its rise,
i.e. when the cups' vacuum is gone (cup venting) — the last instant a pressure sensor can see;
the block's separation follows it by the time it takes to drift clear of the lips. The defaults
(in ``conf/label``) and the accuracy of the rule against the virtual cell's true separation and
venting times are reported in ``results/data/label_summary.json`` (``detection``).

**Windows** (:func:`lift_windows`): end times ``t_end = k·t_step`` (k = 0, 1, …) up to the loss
(failed lift) or the end of the log (held lift); each holds ``h`` specific-force samples
``s(t_end − (h−1−j)·t_step)``, j = 0..h−1 (oldest first), linearly interpolated from the 125 Hz
interim samples, with times before the motion start padded by ``s_0 = s(0)``. A failed lift gives
label 1 for the window ending at ``floor(t_loss/t_step)·t_step`` and 0 for every earlier one,
nothing after; a held lift gives 0 everywhere.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy.ndimage import median_filter

from gompst.data.augment import AugmentConfig
from gompst.data.ingest import S_COLS

log = logging.getLogger(__name__)

P_ATM_KPA = 101.325


@dataclass(frozen=True)
class LossDetector:
    """Suction-loss rule (module docstring; the ``label.detector`` group, values and reasons in
    ``conf/label/default.yaml``). Times in s, pressures absolute in kPa. Raises ``ValueError``
    for a value out of range."""

    p_atm_kpa: float
    baseline_s: float
    median_samples: int
    min_vacuum_kpa: float
    lost_fraction: float
    onset_fraction: float
    confirm_s: float
    k_sigma: float

    def __post_init__(self) -> None:
        for key in ("onset_fraction", "lost_fraction"):
            if not 0.0 < getattr(self, key) < 1.0:
                raise ValueError(f"'{key}' must be in (0, 1), got {getattr(self, key)}")
        if self.median_samples < 1 or self.median_samples % 2 == 0:
            raise ValueError(f"'median_samples' must be odd, got {self.median_samples}")
        if self.baseline_s <= 0 or self.confirm_s < 0 or self.k_sigma <= 0:
            raise ValueError("'baseline_s' and 'k_sigma' must be > 0, 'confirm_s' >= 0")

    def detect(self, t_s: np.ndarray, p_kpa: np.ndarray) -> LossDetection:
        """Apply the rule to one lift's pressure samples ``t_s`` (M,) [s from the motion start]
        and ``p_kpa`` (M,) [kPa absolute], ``t_s`` strictly increasing."""
        t = np.asarray(t_s, dtype=float)
        p = np.asarray(p_kpa, dtype=float)
        if t.shape != p.shape or t.ndim != 1 or t.size < 3:
            raise ValueError(f"pressure trace: need matching 1-D arrays of ≥ 3 samples, {t.shape}")
        pf = median_filter(p, size=self.median_samples, mode="mirror")
        base = t < 0.0
        if np.count_nonzero(base) >= 3:
            base &= t >= t[base][-1] - self.baseline_s
        else:
            base = t <= t[0] + self.baseline_s
        base_p = p[base]
        p_hold = float(np.median(base_p))
        sigma = float(1.4826 * np.median(np.abs(base_p - p_hold)))
        v0 = self.p_atm_kpa - p_hold
        if v0 < self.min_vacuum_kpa:
            return LossDetection("no_grasp", math.nan, p_hold, sigma, v0, math.nan)
        lost = pf - p_hold >= self.lost_fraction * v0
        if not lost[-1]:
            return LossDetection("held", math.nan, p_hold, sigma, v0, math.nan)
        first = int(np.flatnonzero(~lost)[-1]) + 1 if (~lost).any() else 0
        if t[-1] - t[first] < self.confirm_s:
            return LossDetection("held", math.nan, p_hold, sigma, v0, math.nan)
        p_end = float(np.median(pf[first:][t[first:] >= t[-1] - self.confirm_s]))
        rise = p_end - p_hold
        lam = (pf - p_hold) / rise  # 0 holding, 1 at the final (lost) level
        margin = self.k_sigma * sigma / rise
        level = float(np.clip(self.onset_fraction, margin, 1.0 - margin))
        if first == 0:  # lost from the first sample on
            return LossDetection("failed", float(t[0]), p_hold, sigma, v0, p_end)
        # the first time the level is reached after the final lost run begins; noise on the
        # plateau later cannot move it
        above = np.flatnonzero(lam[first - 1 :] >= level)
        if above.size == 0:  # the rise never completes the level (cannot happen: p_end ≥ it)
            return LossDetection("held", math.nan, p_hold, sigma, v0, math.nan)
        k = first - 1 + int(above[0])
        prev = np.flatnonzero(lam[:k] < level)
        if prev.size == 0:
            return LossDetection("failed", float(t[0]), p_hold, sigma, v0, p_end)
        i = int(prev[-1])  # lam[i] < level <= lam[i + 1]: interpolate the crossing linearly
        frac = (level - lam[i]) / (lam[i + 1] - lam[i])
        t_loss = float(t[i] + frac * (t[i + 1] - t[i]))
        return LossDetection("failed", t_loss, p_hold, sigma, v0, p_end)


@dataclass(frozen=True)
class LabelSettings:
    """The ``label`` group: window spacing ``t_step_s`` (s), the history lengths ``h_values``,
    the train share ``train_fraction`` of the lifts, the split/augmentation ``seed``, the
    augmentation (``epsilon``, ``augment_failure``, ``augment_success``, ``symmetry``: see
    :class:`~gompst.data.augment.AugmentConfig`) and the suction-loss ``detector``."""

    t_step_s: float
    h_values: tuple[int, ...]
    train_fraction: float
    seed: int
    epsilon: float
    augment_failure: int
    augment_success: int
    symmetry: str
    detector: LossDetector

    def __post_init__(self) -> None:
        if not self.h_values or min(self.h_values) < 1:
            raise ValueError(f"'h_values' must be positive history lengths, got {self.h_values}")
        if not 0.0 < self.train_fraction < 1.0:
            raise ValueError(f"'train_fraction' must be in (0, 1), got {self.train_fraction}")
        _ = self.augment  # the augmentation's own checks, at construction

    @property
    def augment(self) -> AugmentConfig:
        return AugmentConfig(
            self.epsilon, self.augment_failure, self.augment_success, self.symmetry
        )


@dataclass(frozen=True)
class LossDetection:
    """Outcome of :meth:`LossDetector.detect`: ``status`` in {held, failed, no_grasp},
    ``t_loss_s`` (from the motion start; nan unless failed), ``p_hold_kpa``, ``noise_kpa``
    (σ), ``vacuum_kpa`` (V0) and ``p_end_kpa`` (the final lost level; nan unless failed)."""

    status: str
    t_loss_s: float
    p_hold_kpa: float
    noise_kpa: float
    vacuum_kpa: float
    p_end_kpa: float

    @property
    def failed(self) -> bool:
        return self.status == "failed"


def window_columns(h: int) -> list[str]:
    """``s{j}_x, s{j}_y, s{j}_z`` for j = 0..h−1, oldest first."""
    return [f"s{j}_{ax}" for j in range(h) for ax in ("x", "y", "z")]


def lift_windows(
    t_s: np.ndarray,
    s: np.ndarray,
    h: int,
    t_step_s: float,
    t_loss_s: float | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Windows of one lift (module docstring).

    ``t_s`` (N,) sample times from the motion start [s], ``s`` (N, 3) specific force [m/s², tool
    frame], ``t_loss_s`` the loss time or ``None`` for a held lift. Returns ``x`` (K, h, 3),
    ``labels`` (K,) int8 and ``t_end`` (K,) [s]. A lift whose loss precedes the motion start
    gives no windows.
    """
    if h < 1 or t_step_s <= 0:
        raise ValueError(f"h must be ≥ 1 and t_step > 0, got h={h}, t_step={t_step_s}")
    t = np.asarray(t_s, dtype=float)
    s = np.asarray(s, dtype=float)
    if t[0] > 0.0:
        raise ValueError(f"samples start at {t[0]} s, after the motion start: cannot pad with s_0")
    t_last = t[-1] if t_loss_s is None else min(t_loss_s, t[-1])
    if t_last < 0.0:
        return np.empty((0, h, 3)), np.empty(0, dtype=np.int8), np.empty(0)
    k_max = math.floor(t_last / t_step_s + 1e-9)
    t_end = t_step_s * np.arange(k_max + 1)
    offsets = t_step_s * (np.arange(h) - (h - 1))
    times = np.maximum(t_end[:, None] + offsets[None, :], 0.0)  # pad with s_0 before t = 0
    x = np.stack([np.interp(times, t, s[:, a]) for a in range(3)], axis=-1)
    labels = np.zeros(k_max + 1, dtype=np.int8)
    if t_loss_s is not None:
        labels[-1] = 1
    return x, labels, t_end


def split_lifts(
    lifts: pd.DataFrame, train_fraction: float, rng: np.random.Generator
) -> dict[str, str]:
    """Assign every lift id to ``train`` or ``test``: whole trajectories, stratified by (mass,
    detected outcome) so both splits see failures of every mass; ``rng`` makes it reproducible.
    Needs columns ``lift_id``, ``mass_kg``, ``failed``."""
    if not 0.0 < train_fraction < 1.0:
        raise ValueError(f"label.train_fraction must be in (0, 1), got {train_fraction}")
    out: dict[str, str] = {}
    for _, group in lifts.sort_values("lift_id").groupby(["mass_kg", "failed"], sort=True):
        ids = group["lift_id"].to_numpy()
        order = rng.permutation(ids.size)
        n_train = round(train_fraction * ids.size)
        if ids.size >= 2:
            n_train = min(max(n_train, 1), ids.size - 1)
        for rank, idx in enumerate(order):
            out[str(ids[idx])] = "train" if rank < n_train else "test"
    return out


def windows_frame(
    samples: pd.DataFrame,
    lifts: pd.DataFrame,
    h: int,
    t_step_s: float,
) -> pd.DataFrame:
    """Window table for all lifts (processed format minus augmentation/split columns).

    ``samples``: interim samples (``lift_id, t_s, s_x, s_y, s_z``); ``lifts``: one row per lift
    with ``lift_id``, ``mass_kg``, ``status`` and ``t_loss_s``; lifts with status ``no_grasp``
    are skipped.
    """
    cols = window_columns(h)
    parts = []
    by_lift = {k: g for k, g in samples.groupby("lift_id", sort=False)}
    for row in lifts.itertuples(index=False):
        if row.status == "no_grasp":
            continue
        g = by_lift[row.lift_id]
        t_loss = float(row.t_loss_s) if row.status == "failed" else None
        x, y, t_end = lift_windows(
            g["t_s"].to_numpy(), g[list(S_COLS)].to_numpy(), h, t_step_s, t_loss
        )
        if len(y) == 0:
            continue
        frame = pd.DataFrame(x.reshape(len(y), 3 * h), columns=cols)
        frame["mass_kg"] = float(row.mass_kg)
        frame["label"] = y
        frame["lift_id"] = row.lift_id
        frame["t_end_s"] = t_end
        parts.append(frame)
    if not parts:
        return pd.DataFrame(columns=[*cols, "mass_kg", "label", "lift_id", "t_end_s"])
    return pd.concat(parts, ignore_index=True)


def detect_all(pressure: pd.DataFrame, lifts: pd.DataFrame, detector: LossDetector) -> pd.DataFrame:
    """Per-lift detection table: ``lifts`` plus ``status``, ``failed``, ``t_loss_s``,
    ``p_hold_kpa``, ``noise_kpa``, ``vacuum_kpa``, ``p_end_kpa``."""
    rows = []
    by_lift = {k: g for k, g in pressure.groupby("lift_id", sort=False)}
    for lift_id in lifts["lift_id"]:
        g = by_lift[lift_id]
        d = detector.detect(g["t_s"].to_numpy(), g["p_kpa"].to_numpy())
        rows.append(
            {
                "lift_id": lift_id,
                "status": d.status,
                "failed": d.failed,
                "t_loss_s": d.t_loss_s,
                "p_hold_kpa": d.p_hold_kpa,
                "noise_kpa": d.noise_kpa,
                "vacuum_kpa": d.vacuum_kpa,
                "p_end_kpa": d.p_end_kpa,
            }
        )
    return lifts.merge(pd.DataFrame(rows), on="lift_id", how="left", validate="one_to_one")


@dataclass(frozen=True)
class StaticVacuum:
    """The vacuum the pressure sensor reads at rest with the block grasped, over the lifts of a
    detection table (:func:`detect_all`): median and 5/95 % of the per-lift ``V0`` (kPa gauge),
    of ``n_lifts`` grasped lifts (``no_grasp`` lifts excluded)."""

    median_kpa: float
    p5_kpa: float
    p95_kpa: float
    n_lifts: int

    @classmethod
    def from_detections(cls, detections: pd.DataFrame, source: str = "detections") -> StaticVacuum:
        """Raises ``ValueError`` naming ``source`` when it has no ``vacuum_kpa``/``status``
        column or no grasped lift."""
        for col in ("vacuum_kpa", "status"):
            if col not in detections.columns:
                raise ValueError(f"{source}: column '{col}' is missing")
        v = detections.loc[detections["status"] != "no_grasp", "vacuum_kpa"].astype(float)
        v = v[np.isfinite(v)]
        if v.empty:
            raise ValueError(f"{source}: no grasped lift with a finite 'vacuum_kpa'")
        return cls(
            median_kpa=float(np.median(v)),
            p5_kpa=float(np.percentile(v, 5)),
            p95_kpa=float(np.percentile(v, 95)),
            n_lifts=int(v.size),
        )

    def to_json(self) -> dict[str, float | int]:
        return {
            "median_kpa": round(self.median_kpa, 3),
            "p5_kpa": round(self.p5_kpa, 3),
            "p95_kpa": round(self.p95_kpa, 3),
            "n_lifts": self.n_lifts,
        }


def _timing(err: np.ndarray, n: int, tolerances: dict[str, float]) -> dict[str, Any]:
    out: dict[str, Any] = {
        f"within_{name}": (float(np.sum(np.abs(err) <= tol + 1e-9)) / n if n else None)
        for name, tol in tolerances.items()
    }
    if err.size:
        out.update(
            error_median_s=float(np.median(err)),
            error_abs_p95_s=float(np.percentile(np.abs(err), 95)),
            error_min_s=float(err.min()),
            error_max_s=float(err.max()),
        )
    return out


def detection_accuracy(
    detections: pd.DataFrame,
    pressure_period_s: float,
    t_step_s: float,
    joint_period_s: float = 0.008,
) -> dict[str, Any] | None:
    """Detection against the cell's truth (``truth_failed``, ``truth_t_fail_s``, optional
    ``truth_t_vent_s``), or ``None`` without truth.

    Reports misses, held lifts labelled failed (must be 0) and, for the detected loss time
    against the cell's separation time (``vs_separation``) and against the time all cups are
    vented (``vs_venting``), the fraction within 2 pressure-sampling periods, 2 joint periods and
    2 ``t_step``, and the error distribution [s] (detected − true)."""
    if "truth_failed" not in detections or detections["truth_failed"].isna().all():
        return None
    d = detections[detections["truth_failed"].notna()]
    truth = d["truth_failed"].astype(bool).to_numpy()
    det = d["failed"].to_numpy(dtype=bool)
    n_fail = int(truth.sum())
    tolerances = {
        "2_pressure_periods": 2 * pressure_period_s,
        "2_joint_periods": 2 * joint_period_s,
        "2_t_step": 2 * t_step_s,
    }
    out: dict[str, Any] = {
        "n_lifts_with_truth": len(d),
        "n_true_failures": n_fail,
        "n_true_held": int((~truth).sum()),
        "held_labelled_failed": int(np.sum(~truth & det)),
        "failures_missed": int(np.sum(truth & ~det)),
        "pressure_period_s": pressure_period_s,
        "joint_period_s": joint_period_s,
        "t_step_s": t_step_s,
    }
    err = (d["t_loss_s"] - d["truth_t_fail_s"]).to_numpy()[truth & det]
    out["vs_separation"] = _timing(err[np.isfinite(err)], n_fail, tolerances)
    if "truth_t_vent_s" in d and d["truth_t_vent_s"].notna().any():
        err = (d["t_loss_s"] - d["truth_t_vent_s"]).to_numpy()[truth & det]
        err = err[np.isfinite(err)]
        out["vs_venting"] = _timing(err, n_fail, tolerances)
    return out


def summary_counts(tables: dict[str, pd.DataFrame]) -> dict[str, Any]:
    """Counts per split, label, mass and augmentation for one h: ``{split: {...}}``."""
    out: dict[str, Any] = {}
    for split, df in tables.items():
        entry: dict[str, Any] = {
            "rows": len(df),
            "lifts": int(df["lift_id"].nunique()),
            "label_0": int((df["label"] == 0).sum()),
            "label_1": int((df["label"] == 1).sum()),
            "augmented": int(df["augmented"].sum()),
            "per_mass": {},
        }
        for mass, g in df.groupby("mass_kg"):
            entry["per_mass"][f"{mass:g}"] = {
                "label_0": int((g["label"] == 0).sum()),
                "label_1": int((g["label"] == 1).sum()),
                "lifts": int(g["lift_id"].nunique()),
            }
        out[split] = entry
    return out


def label_dataset(
    samples: pd.DataFrame,
    pressure: pd.DataFrame,
    lifts: pd.DataFrame,
    h_values: Sequence[int],
    t_step_s: float,
    detector: LossDetector,
    train_fraction: float,
    augment_cfg: Any,
    rng: np.random.Generator,
) -> tuple[pd.DataFrame, dict[int, dict[str, pd.DataFrame]]]:
    """Detect, split, window and augment: (per-lift detections with ``split``,
    ``{h: {"train": df, "test": df}}``). The same split serves every ``h``; augmentation draws
    from ``rng`` after the split, in increasing ``h``."""
    from gompst.data.augment import augment

    detections = detect_all(pressure, lifts, detector)
    usable = detections[detections["status"] != "no_grasp"]
    split = split_lifts(usable, train_fraction, rng)
    detections["split"] = detections["lift_id"].map(split).fillna("none")
    tables: dict[int, dict[str, pd.DataFrame]] = {}
    for h in sorted(set(int(v) for v in h_values)):
        windows = windows_frame(samples, detections, h, t_step_s)
        windows["split"] = windows["lift_id"].map(split)
        train = windows[windows["split"] == "train"].drop(columns="split")
        test = windows[windows["split"] == "test"].drop(columns="split")
        test = test.assign(augmented=False).reset_index(drop=True)
        tables[h] = {"train": augment(train, h, augment_cfg, rng), "test": test}
    return detections, tables
