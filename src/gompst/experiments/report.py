"""The report stage's tables: the paper's Table 1 from the plans and trials tables.

:func:`summarise` turns the plans table (one row per computed trajectory, see
:mod:`gompst.experiments.planning`) and the trials table (one row per execution in the cell, see
:mod:`gompst.experiments.evaluate`) into the long-form Table 1 (:data:`TABLE1_COLUMNS`, one row
per variant and mass); :func:`format_markdown` and :func:`format_latex` lay it out as the paper's
Table 1 (success rate, motion time and compute time per mass and method, and the speedup of the
headline GOMP-ST over multimodal GOMP-FIT); :func:`metrics` gives the DVC metrics.

Definitions (as in the paper): success rate = successful trials / executed trials over all
problems of a mass; motion time = mean over the problems of the planned trajectory's duration;
speedup = 1 − t(GOMP-ST headline) / t(GOMP-FIT multimodal), per mass.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from gompst.experiments.cases import ExperimentCases, Variant
from gompst.experiments.evaluate import SUCCESS_OUTCOME

TABLE1_COLUMNS = (
    "method",
    "h",
    "d_safe",
    "mass_kg",
    "trials",
    "successes",
    "success_rate",
    "motion_time_s",
    "compute_time_s",
    "min_clearance_m",
)


class ReportInputError(ValueError):
    """The plans or trials table is missing a column or does not match the cases."""


def _require(df: pd.DataFrame, columns: Iterable[str], name: str) -> None:
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise ReportInputError(f"{name}: missing column(s) {', '.join(missing)}")


def summarise(cases: ExperimentCases, plans: pd.DataFrame, trials: pd.DataFrame) -> pd.DataFrame:
    """Long-form Table 1: one row per (variant, mass) in column order, then mass order.

    Columns :data:`TABLE1_COLUMNS` plus ``variant`` (the :class:`Variant`), ``plans``
    (problems planned for that cell), ``feasible_plans`` and ``errors`` (executions that raised).
    ``success_rate`` is NaN where no trial ran, ``motion_time_s`` / ``compute_time_s`` where no
    plan is feasible. ``min_clearance_m``: the smallest executed clearance of those trials (m,
    between the simulated robot, gripper and held block and the obstacles; NaN where none ran).
    """
    _require(plans, ("plan_id", "feasible", "motion_time_s", "compute_time_s"), "plans table")
    _require(
        trials,
        ("plan_id", "mass_kg", "trial", "success", "outcome", "min_clearance_m"),
        "trials table",
    )
    by_plan = plans.set_index("plan_id")
    rows = []
    for variant in cases.variants:
        for mass in cases.masses_kg:
            evals = [
                e
                for e in cases.evaluations
                if e.variant == variant and math.isclose(e.mass_kg, mass)
            ]
            plan_ids = [e.plan_id for e in evals]
            missing = [p for p in plan_ids if p not in by_plan.index]
            if missing:
                raise ReportInputError(f"plans table: no row for plan(s) {', '.join(missing)}")
            p = by_plan.loc[plan_ids]
            feasible = p[p["feasible"].astype(bool)]
            t = trials[trials["plan_id"].isin(plan_ids) & np.isclose(trials["mass_kg"], mass)]
            errors = int((t["outcome"] == "error").sum())
            t = t[t["outcome"] != "error"]
            n_trials = len(t)
            successes = int(t["success"].astype(bool).sum())
            rows.append(
                {
                    "method": variant.method,
                    "h": variant.h,
                    "d_safe": variant.d_safe,
                    "mass_kg": mass,
                    "trials": n_trials,
                    "successes": successes,
                    "success_rate": successes / n_trials if n_trials else math.nan,
                    "motion_time_s": _mean(feasible["motion_time_s"]),
                    "compute_time_s": _mean(feasible["compute_time_s"]),
                    "min_clearance_m": _min(t["min_clearance_m"]),
                    "variant": variant,
                    "plans": len(plan_ids),
                    "feasible_plans": len(feasible),
                    "errors": errors,
                }
            )
    table = pd.DataFrame(rows)
    table["h"] = table["h"].astype("Int64")
    return table


def _min(values: pd.Series) -> float:
    values = pd.to_numeric(values, errors="coerce").dropna()
    return float(values.min()) if len(values) else math.nan


def _mean(values: pd.Series) -> float:
    values = pd.to_numeric(values, errors="coerce").dropna()
    return float(values.mean()) if len(values) else math.nan


def to_csv(table: pd.DataFrame) -> str:
    """The long-form CSV: exactly :data:`TABLE1_COLUMNS`, empty where not applicable."""
    out = table.loc[:, list(TABLE1_COLUMNS)].copy()
    return out.to_csv(index=False, float_format="%.6g", na_rep="")


def speedups(table: pd.DataFrame, headline: Variant) -> dict[float, float]:
    """Speedup of ``headline`` over multimodal GOMP-FIT per mass: 1 − t_headline / t_multimodal.

    Masses where either motion time is missing are left out.
    """
    out = {}
    for mass in table["mass_kg"].unique():
        rows = table[np.isclose(table["mass_kg"], mass)]
        st = rows[rows["variant"] == headline]["motion_time_s"]
        fit = rows[rows["method"] == "gompfit-multimodal"]["motion_time_s"]
        if len(st) and len(fit) and np.isfinite(st.iloc[0]) and np.isfinite(fit.iloc[0]):
            out[float(mass)] = 1.0 - float(st.iloc[0]) / float(fit.iloc[0])
    return out


def _mass_label(mass: float, train_masses: Iterable[float], latex: bool = False) -> str:
    seen = any(math.isclose(mass, m, abs_tol=1e-9) for m in train_masses)
    text = f"{mass:g}"
    if seen:
        return text + (r"\phantom{*}" if latex else "")
    return text + ("*" if latex else r"\*")


def _cell(value: float, kind: str, latex: bool) -> str:
    if not np.isfinite(value):
        return "n/a"
    if kind == "rate":
        return f"{100 * value:.1f}\\,\\%" if latex else f"{100 * value:.1f} %"
    if kind == "speedup":
        return f"{100 * value:+.0f}\\,\\%" if latex else f"{100 * value:+.0f} %"
    if kind == "ratio":
        return f"{value:.2f}×" if not latex else f"{value:.2f}$\\times$"
    return f"{value:.3f}"


def _grid(table: pd.DataFrame, column: str, variants: tuple[Variant, ...]) -> pd.DataFrame:
    """Masses × variants matrix of ``column``."""
    return table.pivot_table(
        index="mass_kg", columns=table["variant"].map(lambda v: v.key), values=column, dropna=False
    ).reindex(columns=[v.key for v in variants])


@dataclass(frozen=True)
class _Row:
    """One mass row of a Table-1 block: the values per variant, the speedup (NaN if n/a)."""

    mass: float
    values: list[float]
    kind: str
    with_speedup: bool
    speedup: float


def with_time_ratio(table: pd.DataFrame) -> pd.DataFrame:
    """``table`` plus ``time_ratio_to_jgomp``: each motion time over J-GOMP's at the same mass
    (J-GOMP plans one motion for every mass; NaN where either is missing)."""
    out = table.copy()
    jg = out[out["method"] == "jgomp"].groupby("mass_kg")["motion_time_s"].first()
    out["time_ratio_to_jgomp"] = out["motion_time_s"] / out["mass_kg"].map(jg)
    return out


def _blocks(table: pd.DataFrame, cases: ExperimentCases) -> list[tuple[str, list[_Row]]]:
    """The four blocks of Table 1 (success rate, motion time, motion time relative to J-GOMP,
    compute time), mass rows each."""
    variants = cases.variants
    sp = speedups(table, cases.headline)
    table = with_time_ratio(table)
    blocks = []
    for title, column, kind, with_speedup in (
        ("Success rate", "success_rate", "rate", False),
        ("Motion time [s]", "motion_time_s", "time", True),
        ("Motion time / J-GOMP's", "time_ratio_to_jgomp", "ratio", False),
        ("Compute time per plan [s]", "compute_time_s", "time", False),
    ):
        grid = _grid(table, column, variants)
        rows = [
            _Row(
                mass,
                [float(grid.loc[mass, v.key]) for v in variants],
                kind,
                with_speedup,
                sp.get(mass, math.nan),
            )
            for mass in cases.masses_kg
        ]
        blocks.append((title, rows))
    return blocks


def format_markdown(
    table: pd.DataFrame, cases: ExperimentCases, train_masses: Iterable[float], title: str = ""
) -> str:
    """Table 1 as GitHub Markdown: mass rows, method columns, three blocks, speedup column."""
    train_masses = list(train_masses)
    variants = cases.variants
    head = ["Mass [kg]", *[v.label for v in variants], "Speedup"]
    headline_col = 1 + variants.index(cases.headline)
    head[headline_col] = f"**{head[headline_col]}** †"
    lines = []
    if title:
        lines += [f"### {title}", ""]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for block_title, rows in _blocks(table, cases):
        lines.append(f"| **{block_title}** |" + " |" * (len(head) - 1))
        for r in rows:
            cells = [_cell(v, r.kind, False) for v in r.values]
            speed = _cell(r.speedup, "speedup", False) if r.with_speedup else ""
            lines.append(
                f"| {_mass_label(r.mass, train_masses)} | " + " | ".join(cells) + f" | {speed} |"
            )
    lines.append("")
    lines.append(
        "\\* mass unseen in training. † headline GOMP-ST (planner.h, planner.d_safe); Speedup = "
        "1 − t(†) / t(GOMP-FIT multimodal). Success rate over all executed trials of the mass "
        "(trajectories × trials per trajectory); motion and compute time are means over the "
        "problems' feasible plans; n/a: no feasible plan."
    )
    notes = _coverage_notes(table)
    if notes:
        lines += ["", *notes]
    return "\n".join(lines) + "\n"


def _coverage_notes(table: pd.DataFrame) -> list[str]:
    notes = []
    for _, row in table.iterrows():
        if row["feasible_plans"] < row["plans"]:
            notes.append(
                f"- {row['variant'].label} at {row['mass_kg']:g} kg: "
                f"{row['plans'] - row['feasible_plans']} of {row['plans']} plans infeasible "
                "(their trials not executed)."
            )
        if row["errors"]:
            notes.append(
                f"- {row['variant'].label} at {row['mass_kg']:g} kg: {row['errors']} execution(s) "
                "raised an error (not counted as trials)."
            )
    return notes


def _tex_label(v: Variant) -> str:
    if v.method == "gompst":
        return f"$({v.h},{v.d_safe:.2f})$"
    return {
        "jgomp": "",
        "gompfit-unimodal": r"\emph{Unimodal}",
        "gompfit-multimodal": r"\emph{Multimodal}",
        "uod-toppra": r"\emph{Joint limits}",
        "uod-toppra-multimodal": r"\emph{Multimodal}",
    }[v.method]


def format_latex(table: pd.DataFrame, cases: ExperimentCases, train_masses: Iterable[float]) -> str:
    """Table 1 as a booktabs LaTeX tabular in the paper's layout (needs ``booktabs``)."""
    train_masses = list(train_masses)
    variants = cases.variants
    n = len(variants) + 2
    groups = [
        ("J-GOMP", [v for v in variants if v.method == "jgomp"]),
        ("GOMP-FIT", [v for v in variants if v.method.startswith("gompfit")]),
        ("UOD + TOPP-RA", [v for v in variants if v.method.startswith("uod-toppra")]),
        ("GOMP-ST $(h, d_\\mathrm{safe})$", [v for v in variants if v.method == "gompst"]),
    ]
    head1, rules, col = [r"\textbf{Mass}"], [], 2
    for name, members in groups:
        if not members:
            continue
        if len(members) == 1:
            head1.append(f"\\textbf{{{name}}}")
        else:
            head1.append(f"\\multicolumn{{{len(members)}}}{{c}}{{\\textbf{{{name}}}}}")
            rules.append(f"\\cmidrule(lr){{{col}-{col + len(members) - 1}}}")
        col += len(members)
    head1.append(r"\textbf{Speedup}")
    head2 = [r"\textbf{[kg]}", *[_tex_label(v) for v in variants], ""]
    out = [
        "% Generated by stages/report.py from the plans and trials tables; do not edit.",
        r"\begin{tabular}{c" + "r" * (n - 1) + r"}\toprule",
        " & ".join(head1) + r" \\",
        *rules,
        " & ".join(head2) + r" \\",
        r"\midrule",
    ]
    for block_title, rows in _blocks(table, cases):
        out.append(f"\\multicolumn{{{n}}}{{c}}{{\\textbf{{{block_title}}}}} \\\\")
        out.append(r"\midrule")
        for r in rows:
            cells = []
            for v, value in zip(variants, r.values, strict=True):
                text = _cell(value, r.kind, True)
                cells.append(f"\\textbf{{{text}}}" if v == cases.headline else text)
            speed = _cell(r.speedup, "speedup", True) if r.with_speedup else ""
            out.append(
                " & ".join([_mass_label(r.mass, train_masses, True), *cells, speed]) + r" \\"
            )
        out.append(r"\midrule")
    out[-1] = r"\bottomrule"
    out.append(f"\\multicolumn{{{n}}}{{l}}{{\\footnotesize * mass unseen in training.}}")
    out.append(r"\end{tabular}")
    return "\n".join(out) + "\n"


def _num(value: Any) -> float | None:
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def metrics(table: pd.DataFrame, cases: ExperimentCases, plans: pd.DataFrame) -> dict[str, Any]:
    """DVC metrics: headline GOMP-ST and every variant (overall success rate, mean times),
    the speedup per mass and its mean, and plan counts."""
    per_variant = {}
    for variant in cases.variants:
        rows = table[table["variant"] == variant]
        trials = int(rows["trials"].sum())
        per_variant[variant.key] = {
            "success_rate": _num(rows["successes"].sum() / trials) if trials else None,
            "motion_time_s": _num(rows["motion_time_s"].mean()),
            "compute_time_s": _num(rows["compute_time_s"].mean()),
            "trials": trials,
        }
    sp = speedups(table, cases.headline)
    table_plans = plans[plans["kind"] == "table"] if "kind" in plans.columns else plans
    head = per_variant[cases.headline.key]
    return {
        "headline": {
            "h": cases.headline.h,
            "d_safe": cases.headline.d_safe,
            "success_rate": head["success_rate"],
            "motion_time_s": head["motion_time_s"],
            "speedup_vs_multimodal": _num(np.mean(list(sp.values()))) if sp else None,
        },
        "speedup_by_mass": {f"{m:g}": _num(s) for m, s in sp.items()},
        "methods": per_variant,
        "plans": {
            "total": len(table_plans),
            "feasible": int(table_plans["feasible"].astype(bool).sum()),
        },
        "trials": int(table["trials"].sum()),
    }


def stage_times_markdown(times: dict[str, Any]) -> str:
    """A Markdown table of measured stage wall times (the JSON of
    :func:`gompst.experiments.timing.timed_repro`)."""
    lines = ["| stage | wall time [s] |", "|---|---:|"]
    for s in times.get("stages", []):
        value = "skipped (up to date)" if s.get("skipped") else f"{s['wall_time_s']:.1f}"
        lines.append(f"| `{s['stage']}` | {value} |")
    lines.append(f"| **total** | **{times.get('total_s', math.nan):.1f}** |")
    lines.append("")
    lines.append(
        "Measured with `python -m gompst.experiments.timing` "
        f"(`{times.get('command', 'dvc repro')}`)"
        f" on {times.get('cpus', '?')} CPU(s), {times.get('machine', '')}."
    )
    return "\n".join(lines) + "\n"


def replace_block(text: str, name: str, content: str) -> str:
    """Replace the generated block ``name`` of a Markdown file.

    A block sits between the lines ``<!-- BEGIN name -->`` and ``<!-- END name -->``; everything
    outside the blocks (the hand-written discussion) is kept. Raises ``ValueError`` if the
    markers are missing or out of order.
    """
    begin, end = f"<!-- BEGIN {name} -->", f"<!-- END {name} -->"
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < 0 or j < i:
        raise ValueError(f"markers '{begin}' … '{end}' not found in order")
    return text[: i + len(begin)] + "\n" + content.rstrip("\n") + "\n" + text[j:]


# The paper's Table 1 (Avigal et al., GOMP-ST): success rate [%] and mean motion time [s] per
# mass and column, transcribed from its table "experiments_mass"; keys are Variant.key.
PAPER_TABLE1: dict[str, dict[float, tuple[float, float]]] = {
    "jgomp": {1.3: (0.0, 1.355), 1.5: (0.0, 1.355), 1.6: (0.0, 1.355), 1.7: (0.0, 1.355)},
    "gompfit-unimodal": {
        1.3: (0.0, 1.333),
        1.5: (0.0, 1.387),
        1.6: (0.0, 1.472),
        1.7: (33.3, 1.728),
    },
    "gompfit-multimodal": {
        1.3: (100.0, 2.304),
        1.5: (100.0, 2.827),
        1.6: (100.0, 2.827),
        1.7: (100.0, 4.459),
    },
    "gompst-h1-d0.50": {1.3: (0.0, 1.440), 1.5: (0.0, 1.525), 1.6: (0.0, 1.643), 1.7: (0.0, 1.173)},
    "gompst-h6-d0.05": {
        1.3: (100.0, 2.637),
        1.5: (100.0, 2.763),
        1.6: (100.0, 2.795),
        1.7: (100.0, 2.432),
    },
    "gompst-h6-d0.50": {
        1.3: (100.0, 1.931),
        1.5: (100.0, 1.984),
        1.6: (93.3, 1.807),
        1.7: (100.0, 1.856),
    },
    "gompst-h6-d0.95": {
        1.3: (0.0, 1.728),
        1.5: (66.7, 1.781),
        1.6: (100.0, 1.781),
        1.7: (33.3, 1.792),
    },
}


def format_vs_paper(table: pd.DataFrame, cases: ExperimentCases, title: str = "") -> str:
    """Table 1 of the cell beside the paper's: per mass and column ``cell / paper`` for the
    success rate and for the motion time relative to J-GOMP's (the paper's J-GOMP took 1.355 s;
    the ratio compares motions of robots with different limits)."""
    table = with_time_ratio(table)
    variants = [v for v in cases.variants if v.key in PAPER_TABLE1]
    head = ["Mass [kg]", *[v.label for v in variants]]
    lines = [f"### {title}", ""] if title else []
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    blocks = (
        ("Success rate: cell / paper", "success_rate"),
        ("Motion time / J-GOMP's: cell / paper", "time_ratio_to_jgomp"),
    )
    for block, column in blocks:
        lines.append(f"| **{block}** |" + " |" * (len(head) - 1))
        for mass in cases.masses_kg:
            cells = []
            for v in variants:
                row = table[(table["variant"] == v) & np.isclose(table["mass_kg"], mass)]
                ours = float(row[column].iloc[0]) if len(row) else math.nan
                paper = PAPER_TABLE1[v.key].get(round(float(mass), 1))
                if paper is None:
                    cells.append(
                        _cell(ours, "rate" if column == "success_rate" else "ratio", False)
                    )
                    continue
                if column == "success_rate":
                    cells.append(f"{_cell(ours, 'rate', False)} / {paper[0]:.1f} %")
                else:
                    ref = paper[1] / PAPER_TABLE1["jgomp"][round(float(mass), 1)][1]
                    cells.append(f"{_cell(ours, 'ratio', False)} / {ref:.2f}×")
            lines.append(f"| {mass:g} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        "Each cell: this virtual cell / the paper's Table 1. Motion times as the ratio to J-GOMP's "
        "own motion at the mass (here J-GOMP plans "
        + ", ".join(
            f"{t:.3f} s" for t in sorted(set(table[table["method"] == "jgomp"]["motion_time_s"]))
        )
        + " on average over the problems; the paper's J-GOMP 1.355 s)."
    )
    return "\n".join(lines) + "\n"


def trial_outcomes(trials: pd.DataFrame) -> dict[str, Any]:
    """Counts of the executed trials by outcome (``trials``, ``held``, ``failed`` and one count per
    failure outcome, e.g. ``dropped``), and ``median_drop_time_s``: the median time of the
    separation after the motion start over the dropped trials (None if none dropped). Error rows
    (``trial`` < 0, an execution that raised) are counted as ``errors``, not as trials."""
    _require(trials, ("trial", "outcome", "success", "t_fail_s"), "trials table")
    ran = trials[trials["trial"] >= 0]
    counts = ran["outcome"].value_counts()
    out: dict[str, Any] = {
        "trials": len(ran),
        "held": int(ran["success"].astype(bool).sum()),
        "failed": int((~ran["success"].astype(bool)).sum()),
        "errors": int((trials["trial"] < 0).sum()),
    }
    out.update({str(k): int(v) for k, v in counts.items() if str(k) != SUCCESS_OUTCOME})
    drops = pd.to_numeric(ran.loc[ran["outcome"] == "dropped", "t_fail_s"], errors="coerce")
    out["median_drop_time_s"] = float(drops.median()) if drops.notna().any() else None
    return out


def peak_along(
    plans: pd.DataFrame,
    variant: Variant,
    masses_kg: Iterable[float],
    evaluate,
) -> dict[str, dict[str, float]]:
    """Peak of a quantity along ``variant``'s feasible plan of each problem, per mass:
    ``{problem: {f"{mass:g}": max}}``. ``evaluate(trajectory_path, mass_kg) -> (N,)`` gives the
    quantity on a plan (e.g. a learned constraint's g_θ per window). A problem without a
    feasible plan of the variant is left out; a mass-independent plan (``mass_kg`` empty, as
    J-GOMP's) serves every mass."""
    rows = plans[(plans["method"] == variant.method) & plans["feasible"].astype(bool)]
    if variant.method == "gompst":
        rows = rows[(rows["h"] == variant.h) & np.isclose(rows["d_safe"], variant.d_safe)]
    out: dict[str, dict[str, float]] = {}
    for problem in sorted({str(p) for p in rows["problem"]}):
        of_problem = rows[rows["problem"] == problem]
        peaks = {}
        for mass in masses_kg:
            mass_free = of_problem["mass_kg"].isna()
            match = of_problem[mass_free | np.isclose(of_problem["mass_kg"].fillna(-1), mass)]
            if len(match):
                peaks[f"{mass:g}"] = float(np.max(evaluate(match.iloc[0]["trajectory"], mass)))
        out[problem] = peaks
    return out
