"""Self-supervised data collection: the paper's boundary search (§4.3).

For every (mass, grasp angle) the search walks a grid of Ruckig limits — ``a_max`` levels
(m/s², increasing) × ``j_max`` levels (m/s³, increasing) — one lift at a time:

* **ascend**: start at the lowest ``a_max`` and the lowest ``j_max``; while the lift holds, raise
  ``j_max`` one level (at the top ``j_max`` level, raise ``a_max`` instead);
* on the first failure switch to **trace**: after a failure lower ``j_max`` one level, after a
  hold raise ``a_max`` one level — so consecutive lifts alternate across the failure boundary
  and follow it from the low-``a_max``/high-``j_max`` corner to high ``a_max``;
* stop when ``a_max`` runs past its top level, when a lift fails at the lowest ``j_max`` (every
  faster profile fails too), or after ``max_lifts_per_walk`` lifts.

A walk makes at most ``n_j − 1`` steps up, as many down and ``n_a − 1`` to the right, so it
visits at most ``n_a + 2·n_j − 2`` cells. ``passes`` walks per (mass, angle) repeat the
search with fresh per-lift randomisation; pass ``p`` of ``P`` shifts every level by ``p/P`` of a
grid step (geometrically), so the passes fill the space between grid lines near the boundary.

The search decides failure **from the logged pressure** (the :class:`~gompst.data.label
.LossDetector` applied to the raw log by :func:`judge_log`, as on hardware), never from the
cell's truth; the truth is recorded next to it for diagnostics. The lift itself is an argument
(:data:`LiftFunction`): the virtual cell's is :class:`gompst.cell.collection.CellLift`, a
hardware cell would pass its own. Every lift writes one raw-log folder. Walks are independent
and fan out over the batch backend (:mod:`gompst.parallel`: local processes or Ray); each
lift's seed derives from the config seed and the lift's (mass, angle, pass, step) indices
through ``numpy.random.SeedSequence``, so the results do not depend on the number of workers or
their scheduling. Lift folders are named by the cell (``LiftRequest.lift_id``: mass, angle,
limits and seed).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from gompst.parallel import Backend, run_chunks

log = logging.getLogger(__name__)

LIFT_TABLE_COLUMNS = (
    "lift_id",
    "mass_kg",
    "grasp_angle_deg",
    "pass_index",
    "step",
    "a_idx",
    "j_idx",
    "a_max",
    "j_max",
    "seed",
    "phase",
    "failed",
    "status",
    "t_loss_s",
    "truth_failed",
    "truth_t_fail_s",
    "peak_specific_force",
    "wall_s",
)


@dataclass(frozen=True)
class SearchStep:
    """One lift of a walk: grid indices, the phase it was chosen in, and its outcome."""

    step: int
    a_idx: int
    j_idx: int
    phase: str
    failed: bool


def boundary_walk(
    n_a: int,
    n_j: int,
    outcome: Callable[[int, int, int], bool | None],
    max_lifts: int | None = None,
) -> list[SearchStep]:
    """Walk an ``n_a × n_j`` grid along the failure boundary (module docstring).

    ``outcome(a_idx, j_idx, step) -> failed`` runs one lift; returning ``None`` (an unusable
    lift) ends the walk. Returns the lifts in order.
    """
    if n_a < 1 or n_j < 1:
        raise ValueError(f"grid must have at least one level per axis, got {n_a} x {n_j}")
    steps: list[SearchStep] = []
    i, k, phase = 0, 0, "ascend"
    limit = max_lifts if max_lifts is not None else n_a + 2 * n_j
    while i < n_a and len(steps) < limit:
        failed = outcome(i, k, len(steps))
        if failed is None:
            break
        steps.append(SearchStep(len(steps), i, k, phase, bool(failed)))
        if failed:
            if k == 0:
                break
            phase = "trace"
            k -= 1
        elif phase == "ascend" and k < n_j - 1:
            k += 1
        else:
            i += 1
    return steps


def levels(lo: float, hi: float, n: int, spacing: str = "log") -> np.ndarray:
    """``n`` increasing levels from ``lo`` to ``hi`` (``"log"`` or ``"linear"`` spacing)."""
    if not (0 < lo < hi) or n < 2:
        raise ValueError(f"levels need 0 < lo < hi and n >= 2, got {lo}, {hi}, {n}")
    if spacing == "log":
        return np.geomspace(lo, hi, n)
    if spacing == "linear":
        return np.linspace(lo, hi, n)
    raise ValueError(f"spacing must be 'log' or 'linear', got {spacing!r}")


def shifted(values: np.ndarray, shift: float, spacing: str) -> np.ndarray:
    """Levels moved by ``shift`` ∈ [0, 1) of a grid step (the last one by the previous step)."""
    if spacing == "log":
        steps = np.diff(np.log(values))
        steps = np.append(steps, steps[-1])
        return values * np.exp(shift * steps)
    steps = np.append(np.diff(values), values[-1] - values[-2])
    return values + shift * steps


@dataclass(frozen=True)
class CollectConfig:
    """Boundary-search settings (the ``collect`` group). ``a_max_range`` [m/s²], ``j_max_range``
    [m/s³], ``n_a``/``n_j`` levels, ``spacing`` (log|linear), ``passes`` per (mass, angle),
    ``max_lifts_per_walk`` (None: the walk's natural bound), ``workers`` processes, ``seed`` of
    the per-lift seeds. Raises ``ValueError`` out of range."""

    masses_kg: tuple[float, ...]
    grasp_angles_deg: tuple[float, ...]
    a_max_range: tuple[float, float]
    j_max_range: tuple[float, float]
    n_a: int
    n_j: int
    spacing: str
    passes: int
    max_lifts_per_walk: int | None
    workers: int
    seed: int

    def __post_init__(self) -> None:
        if not self.masses_kg or not self.grasp_angles_deg:
            raise ValueError("'masses_kg' and 'grasp_angles_deg' must not be empty")
        if any(m <= 0 for m in self.masses_kg):
            raise ValueError(f"'masses_kg' must be positive, got {self.masses_kg}")
        if any(not 0.0 <= a <= 90.0 for a in self.grasp_angles_deg):
            raise ValueError(f"'grasp_angles_deg' must be in [0, 90], got {self.grasp_angles_deg}")
        if self.passes < 1 or self.workers < 1:
            raise ValueError("'passes' and 'workers' must be >= 1")
        for key in ("a_max_range", "j_max_range"):
            if len(getattr(self, key)) != 2:
                raise ValueError(f"'{key}' must be [low, high], got {getattr(self, key)}")
        levels(*self.a_max_range, self.n_a, self.spacing)
        levels(*self.j_max_range, self.n_j, self.spacing)

    def a_levels(self, pass_index: int = 0) -> np.ndarray:
        base = levels(*self.a_max_range, self.n_a, self.spacing)
        return shifted(base, pass_index / self.passes, self.spacing)

    def j_levels(self, pass_index: int = 0) -> np.ndarray:
        base = levels(*self.j_max_range, self.n_j, self.spacing)
        return shifted(base, pass_index / self.passes, self.spacing)


def lift_seed(seed: int, mass_idx: int, angle_idx: int, pass_index: int, step: int) -> int:
    """Deterministic per-lift seed (uint32) from the config seed and the lift's indices."""
    ss = np.random.SeedSequence(entropy=seed, spawn_key=(mass_idx, angle_idx, pass_index, step))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


@dataclass(frozen=True)
class WalkTask:
    """One walk: the (mass, angle, pass) and everything a worker process needs (picklable)."""

    mass_idx: int
    angle_idx: int
    pass_index: int
    config: CollectConfig
    raw_root: str


@dataclass(frozen=True)
class LiftOutcome:
    """What a lift function reports: the raw-log folder name ``lift_id``, the pressure-detected
    ``failed``/``status``/``t_loss_s`` (from the motion start) and the cell's truth
    (``truth_failed``, ``truth_t_fail_s`` from the motion start, ``peak_specific_force``;
    None/nan on hardware)."""

    lift_id: str
    failed: bool
    status: str
    t_loss_s: float
    truth_failed: bool | None = None
    truth_t_fail_s: float = math.nan
    peak_specific_force: float = math.nan


#: ``(mass_kg, grasp_angle_deg, a_max, j_max, seed, raw_root) -> LiftOutcome``
LiftFunction = Callable[[float, float, float, float, int, Path], LiftOutcome]


def run_walk(task: WalkTask, lift_fn: LiftFunction) -> list[dict[str, Any]]:
    """Run one walk; ``lift_fn(mass, angle, a_max, j_max, seed, raw_root)`` runs one lift, writes
    its raw-log folder under ``raw_root`` and judges it (the virtual cell's is
    :class:`gompst.cell.collection.CellLift`). Returns one row per lift (``LIFT_TABLE_COLUMNS``)."""
    cfg = task.config
    mass = cfg.masses_kg[task.mass_idx]
    angle = cfg.grasp_angles_deg[task.angle_idx]
    a_lv = cfg.a_levels(task.pass_index)
    j_lv = cfg.j_levels(task.pass_index)
    rows: list[dict[str, Any]] = []

    def outcome(i: int, k: int, step: int) -> bool | None:
        seed = lift_seed(cfg.seed, task.mass_idx, task.angle_idx, task.pass_index, step)
        started = time.perf_counter()
        res = lift_fn(mass, angle, float(a_lv[i]), float(j_lv[k]), seed, Path(task.raw_root))
        rows.append(
            {
                "lift_id": res.lift_id,
                "mass_kg": mass,
                "grasp_angle_deg": angle,
                "pass_index": task.pass_index,
                "step": step,
                "a_idx": i,
                "j_idx": k,
                "a_max": float(a_lv[i]),
                "j_max": float(j_lv[k]),
                "seed": seed,
                "phase": "",
                "failed": res.failed,
                "status": res.status,
                "t_loss_s": res.t_loss_s,
                "truth_failed": res.truth_failed,
                "truth_t_fail_s": res.truth_t_fail_s,
                "peak_specific_force": res.peak_specific_force,
                "wall_s": time.perf_counter() - started,
            }
        )
        if res.status not in ("held", "failed"):
            log.error("lift %s unusable (%s): ending its walk", res.lift_id, res.status)
            return None
        return res.failed

    steps = boundary_walk(cfg.n_a, cfg.n_j, outcome, cfg.max_lifts_per_walk)
    for row, step in zip(rows, steps, strict=False):
        row["phase"] = step.phase
    return rows


def judge_log(log_dir: Path, detector: Any, result: Any, reader: Any, error: type) -> LiftOutcome:
    """Decide a lift from its raw log's pressure (as on hardware); attach the cell's truth
    (``result.failed``, ``result.t_fail_s`` on the log clock, ``result.peak_specific_force``)."""
    log_dir = Path(log_dir)
    truth_failed = getattr(result, "failed", None)
    t_fail = getattr(result, "t_fail_s", None)
    peak = getattr(result, "peak_specific_force", None)
    try:
        raw = reader(log_dir)
    except error as err:
        log.error("lift log %s is invalid: %s", log_dir, err)
        return LiftOutcome(log_dir.name, False, "invalid_log", math.nan, truth_failed)
    t0 = raw.t_motion_start_s
    d = detector.detect(raw.t_pressure_s - t0, raw.p_kpa)
    return LiftOutcome(
        lift_id=log_dir.name,
        failed=d.failed,
        status=d.status,
        t_loss_s=d.t_loss_s,
        truth_failed=None if truth_failed is None else bool(truth_failed),
        truth_t_fail_s=(float(t_fail) - t0 if truth_failed and t_fail is not None else math.nan),
        peak_specific_force=math.nan if peak is None else float(peak),
    )


def walk_tasks(cfg: CollectConfig, raw_root: Path | str) -> list[WalkTask]:
    """Every (mass, angle, pass) walk, in a fixed order."""
    return [
        WalkTask(m, a, p, cfg, str(raw_root))
        for m in range(len(cfg.masses_kg))
        for a in range(len(cfg.grasp_angles_deg))
        for p in range(cfg.passes)
    ]


def collect_walks(lift_fn: LiftFunction, tasks: list[WalkTask]) -> list[dict[str, Any]]:
    """Run walks one after another with one lift function (a worker's state: the virtual cell's
    :class:`~gompst.cell.collection.CellLift` builds its robot and scene on the first lift)."""
    return [row for task in tasks for row in run_walk(task, lift_fn)]


def collect(
    cfg: CollectConfig,
    raw_root: Path | str,
    lift_fn: LiftFunction,
    progress: bool = True,
    backend: Backend | None = None,
) -> pd.DataFrame:
    """Run every walk and return the lift table, sorted by (mass, angle, pass, step).

    ``backend`` (:func:`gompst.parallel.backend_from_config`; default: local with
    ``cfg.workers`` processes) decides where the walks run; with more than one worker
    ``lift_fn`` must be picklable (a module-level function or an object such as
    :class:`gompst.cell.collection.CellLift`) and, on Ray, every node must see ``raw_root``.
    A walk whose worker dies stops the collection (or, on Ray, is re-run from its first lift:
    its raw-log folders are rewritten with the same bytes).
    """
    tasks = walk_tasks(cfg, raw_root)
    Path(raw_root).mkdir(parents=True, exist_ok=True)
    rows = run_chunks(
        collect_walks,
        lift_fn,
        tasks,
        desc="collect",
        backend=backend if backend is not None else Backend("local", cfg.workers),
        shared_paths=[str(raw_root)],
        progress=progress,
    )
    table = pd.DataFrame(rows, columns=list(LIFT_TABLE_COLUMNS))
    table = table.sort_values(["mass_kg", "grasp_angle_deg", "pass_index", "step"])
    return table.reset_index(drop=True)


def grid_table(lifts: pd.DataFrame) -> pd.DataFrame:
    """The searched grid cells: per (mass, angle, a_idx, j_idx) the number of lifts, failures
    and the cell's label (``failed`` if most lifts failed, ``held`` if none, else ``mixed``)."""
    usable = lifts[lifts["status"].isin(["held", "failed"])]
    g = usable.groupby(["mass_kg", "grasp_angle_deg", "a_idx", "j_idx"], as_index=False).agg(
        lifts=("lift_id", "size"),
        failures=("failed", "sum"),
        a_max_min=("a_max", "min"),
        a_max_max=("a_max", "max"),
        j_max_min=("j_max", "min"),
        j_max_max=("j_max", "max"),
    )
    g["failures"] = g["failures"].astype(int)
    g["outcome"] = np.where(
        g["failures"] == 0, "held", np.where(g["failures"] == g["lifts"], "failed", "mixed")
    )
    return g


def summarise(lifts: pd.DataFrame, wall_s: float, workers: int) -> dict[str, Any]:
    """JSON-able collection summary: counts, failure fraction, agreement with truth, speed."""
    usable = lifts[lifts["status"].isin(["held", "failed"])]
    out: dict[str, Any] = {
        "lifts": len(lifts),
        "usable": len(usable),
        "failed": int(usable["failed"].sum()),
        "held": int((~usable["failed"].astype(bool)).sum()),
        "status": {str(k): int(v) for k, v in lifts["status"].value_counts().sort_index().items()},
        "walks": int(lifts.groupby(["mass_kg", "grasp_angle_deg", "pass_index"]).ngroups),
        "wall_s": wall_s,
        "workers": workers,
        "lifts_per_s": len(lifts) / wall_s if wall_s > 0 else None,
        "per_mass_angle": {
            f"{m:g}kg_{a:g}deg": {"lifts": len(g), "failed": int(g["failed"].sum())}
            for (m, a), g in usable.groupby(["mass_kg", "grasp_angle_deg"])
        },
    }
    truth = usable[usable["truth_failed"].notna()]
    if len(truth):
        agree = truth["failed"].astype(bool) == truth["truth_failed"].astype(bool)
        out["pressure_vs_truth_agreement"] = float(agree.mean())
    return out


def plot_grid(lifts: pd.DataFrame, cfg: CollectConfig, path: Path | str, dpi: int = 80) -> None:
    """``a_max × j_max`` scatter coloured by outcome, one panel per (mass, angle)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

    from gompst.io import atomic_path

    masses, angles = cfg.masses_kg, cfg.grasp_angles_deg
    fig, axes = plt.subplots(
        len(masses),
        len(angles),
        figsize=(2.4 * len(angles) + 0.8, 2.0 * len(masses) + 0.8),
        sharex=True,
        sharey=True,
        squeeze=False,
    )
    a_lv, j_lv = cfg.a_levels(0), cfg.j_levels(0)
    for r, m in enumerate(masses):
        for c, a in enumerate(angles):
            ax = axes[r][c]
            sel = lifts[(lifts["mass_kg"] == m) & (lifts["grasp_angle_deg"] == a)]
            for value in a_lv:
                ax.axvline(value, color="0.92", lw=0.5, zorder=0)
            for value in j_lv:
                ax.axhline(value, color="0.92", lw=0.5, zorder=0)
            held = sel[sel["status"] == "held"]
            fail = sel[sel["status"] == "failed"]
            other = sel[~sel["status"].isin(["held", "failed"])]
            ax.scatter(held["a_max"], held["j_max"], s=12, c="tab:green", marker="o", label="held")
            ax.scatter(fail["a_max"], fail["j_max"], s=16, c="tab:red", marker="x", label="failed")
            if len(other):
                ax.scatter(other["a_max"], other["j_max"], s=16, c="k", marker="s", label="invalid")
            if cfg.spacing == "log":
                ax.set_xscale("log")
                ax.set_yscale("log")
                ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
                ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
                ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_title(f"{m:g} kg, {a:g}°", fontsize=8)
            ax.tick_params(labelsize=7)
            if r == len(masses) - 1:
                ax.set_xlabel("a_max [m/s²]", fontsize=8)
            if c == 0:
                ax.set_ylabel("j_max [m/s³]", fontsize=8)
    handles, labels = [], []
    for ax in axes.flat:  # the legend of every outcome that occurs in some panel
        for hd, lb in zip(*ax.get_legend_handles_labels(), strict=True):
            if lb not in labels:
                handles.append(hd)
                labels.append(lb)
    if handles:
        fig.legend(handles, labels, loc="lower center", fontsize=8, ncol=len(labels))
    n = int(lifts["status"].isin(["held", "failed"]).sum())
    fig.suptitle(
        f"Boundary search: {n} lifts, outcome from the logged pressure (grid: pass 0 levels)",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0.04, 1, 0.97))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)


def collect_and_record(
    cfg: CollectConfig,
    raw_root: Path | str,
    lift_fn: LiftFunction,
    progress: bool = True,
    backend: Backend | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, Any]]:
    """:func:`collect` timed, plus the grid table and the summary."""
    started = time.perf_counter()
    lifts = collect(cfg, raw_root, lift_fn, progress, backend)
    wall = time.perf_counter() - started
    return lifts, grid_table(lifts), summarise(lifts, wall, cfg.workers)


__all__: Sequence[str] = (
    "CollectConfig",
    "LiftOutcome",
    "SearchStep",
    "boundary_walk",
    "collect",
    "collect_and_record",
    "collect_walks",
    "grid_table",
    "judge_log",
    "lift_seed",
    "plot_grid",
    "run_walk",
)
