"""Figures of the experiment (matplotlib, Agg): the suction grid, the success-vs-time scatter and
an example trajectory's specific force against the learned boundary.

Each function takes plain tables/arrays and writes one PNG atomically at modest dpi (< 300 kB).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from gompst.io import atomic_path

DPI = 100


def _save(fig: plt.Figure, path: Path | str) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png", bbox_inches="tight")
    plt.close(fig)


def grid_matrix(grid: pd.DataFrame) -> pd.DataFrame:
    """d_safe × mass matrix of the mean motion time over problems (NaN where none feasible).

    ``grid`` has columns ``d_safe``, ``mass_kg``, ``motion_time_s`` (NaN for infeasible plans).
    """
    return grid.pivot_table(
        index="d_safe", columns="mass_kg", values="motion_time_s", aggfunc="mean", dropna=False
    ).sort_index()


def suction_grid(grid: pd.DataFrame, train_masses: Iterable[float], path: Path | str) -> None:
    """The paper's suction-grid figure: planned trajectory time over d_safe × mass (GOMP-ST).

    Left: bars over the (d_safe, mass) grid as in the paper; right: the same values as an
    annotated map. Training masses are in bold.
    """
    m = grid_matrix(grid)
    d_values, masses = m.index.to_numpy(float), m.columns.to_numpy(float)
    train = [float(t) for t in train_masses]
    fig = plt.figure(figsize=(12, 4.8))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    dd, mm = np.meshgrid(np.arange(len(d_values)), np.arange(len(masses)), indexing="ij")
    z = m.to_numpy(float)
    ok = np.isfinite(z)
    if ok.any():
        norm = plt.Normalize(np.nanmin(z), np.nanmax(z))
        ax3.bar3d(
            dd[ok] - 0.35,
            mm[ok] - 0.35,
            np.zeros(ok.sum()),
            0.7,
            0.7,
            z[ok],
            color=plt.cm.viridis(norm(z[ok])),
            shade=True,
        )
    ax3.set_xticks(range(len(d_values)), [f"{d:.2f}" for d in d_values], fontsize=7)
    ax3.set_yticks(range(len(masses)), [f"{x:g}" for x in masses], fontsize=7)
    for label, mass in zip(ax3.get_yticklabels(), masses, strict=True):
        if any(np.isclose(mass, t) for t in train):
            label.set_fontweight("bold")
    ax3.set_xlabel("$d_\\mathrm{safe}$")
    ax3.set_ylabel("mass [kg]")
    ax3.set_zlabel("trajectory time [s]")
    ax = fig.add_subplot(1, 2, 2)
    im = ax.imshow(z.T, origin="lower", aspect="auto", cmap="viridis")
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            text = f"{z[i, j]:.2f}" if np.isfinite(z[i, j]) else "inf."
            ax.text(i, j, text, ha="center", va="center", fontsize=6, color="w")
    ax.set_xticks(range(len(d_values)), [f"{d:.2f}" for d in d_values], fontsize=7)
    ax.set_yticks(range(len(masses)), [f"{x:g}" for x in masses], fontsize=7)
    for label, mass in zip(ax.get_yticklabels(), masses, strict=True):
        if any(np.isclose(mass, t) for t in train):
            label.set_fontweight("bold")
    ax.set_xlabel("$d_\\mathrm{safe}$")
    ax.set_ylabel("mass [kg] (training masses bold)")
    fig.colorbar(im, ax=ax, label="mean trajectory time [s]")
    problems = ", ".join(sorted(grid["problem"].unique())) if "problem" in grid else ""
    fig.suptitle(f"GOMP-ST planned trajectory time over $d_\\mathrm{{safe}}$ × mass ({problems})")
    _save(fig, path)


def success_vs_time(table: pd.DataFrame, path: Path | str) -> None:
    """Scatter of success rate against mean motion time, one point per (variant, mass).

    ``table`` is the long-form Table 1 with a ``label`` column naming the variant.
    """
    fig, ax = plt.subplots(figsize=(7, 4.5))
    markers = "osD^v<>PXh*"
    for i, (label, rows) in enumerate(table.groupby("label", sort=False)):
        ax.scatter(
            rows["motion_time_s"],
            100 * rows["success_rate"],
            marker=markers[i % len(markers)],
            s=45,
            label=label,
            alpha=0.8,
        )
        for _, r in rows.iterrows():
            if np.isfinite(r["motion_time_s"]) and np.isfinite(r["success_rate"]):
                ax.annotate(
                    f"{r['mass_kg']:g}",
                    (r["motion_time_s"], 100 * r["success_rate"]),
                    textcoords="offset points",
                    xytext=(4, 3),
                    fontsize=6,
                )
    ax.set_xlabel("mean motion time [s]")
    ax.set_ylabel("success rate [%]")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title("Virtual cell: success rate vs motion time (labels: mass in kg)")
    _save(fig, path)


@dataclass(frozen=True)
class ExampleCurve:
    """One trajectory's specific force and learned-constraint value along time.

    ``t_s`` (N,), ``specific_force`` (N, 3) in the tool frame [m/s²], ``g_value`` (N,) the learned
    constraint's output g_θ over the window ending at each waypoint.
    """

    label: str
    t_s: np.ndarray
    specific_force: np.ndarray
    g_value: np.ndarray


def example_boundary(
    curves: Sequence[ExampleCurve], d_safe: float, title: str, path: Path | str
) -> None:
    """Top: ‖s‖ of each trajectory; bottom: g_θ along it against the boundary d_safe."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for curve in curves:
        (line,) = ax1.plot(
            curve.t_s, np.linalg.norm(curve.specific_force, axis=1), label=curve.label
        )
        ax1.plot(curve.t_s, -curve.specific_force[:, 2], ls=":", color=line.get_color(), lw=1)
        ax2.plot(curve.t_s, curve.g_value, color=line.get_color(), label=curve.label)
    ax2.axhline(d_safe, color="k", ls="--", lw=1, label=f"$d_\\mathrm{{safe}}$ = {d_safe:.2f}")
    ax1.set_ylabel("specific force [m/s²]\n(solid ‖s‖, dotted −s_z)")
    ax2.set_ylabel("learned $g_\\theta$ (window)")
    ax2.set_xlabel("time [s]")
    ax2.set_ylim(-0.02, 1.02)
    ax1.grid(alpha=0.3)
    ax2.grid(alpha=0.3)
    if curves:
        ax1.legend(fontsize=7)
    else:
        ax1.text(
            0.5,
            0.5,
            "no feasible trajectory for this example",
            ha="center",
            transform=ax1.transAxes,
        )
    ax2.legend(fontsize=7)
    fig.suptitle(title)
    _save(fig, path)


def regime_map(table: pd.DataFrame, source: str, target: str, path: Path | str) -> None:
    """Success rate (left) and motion time relative to J-GOMP (right) of every method against the
    static cup vacuum of each level of the regime map (``regime_map.csv`` columns)."""
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.0))
    for label, g in table.groupby("label", sort=True):
        g = g.sort_values("static_vacuum_kpa")
        marker = "s" if label == "J-GOMP" else ("^" if "GOMP-FIT" in str(label) else "o")
        axes[0].plot(g["static_vacuum_kpa"], 100 * g["success_rate"], marker=marker, label=label)
        axes[1].plot(g["static_vacuum_kpa"], g["time_ratio_to_jgomp"], marker=marker, label=label)
    vac = table.groupby("level")["static_vacuum_kpa"].first().sort_values()
    for ax in axes:
        ax.set_xlabel(f"static cup vacuum read at rest [kPa]  ({source} → {target})")
        ax.grid(alpha=0.3)
        for v in vac:
            ax.axvline(v, color="0.85", lw=0.6, zorder=0)
    axes[0].set_ylabel("transport success [%]")
    axes[0].set_ylim(-5, 105)
    axes[1].set_ylabel("motion time / J-GOMP's")
    axes[0].set_title("Does the motion keep the grasp?", fontsize=10)
    axes[1].set_title("What does it cost in time?", fontsize=10)
    axes[1].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    _save(fig, path)
