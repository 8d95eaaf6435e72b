"""Table 1 formatting and aggregation, from synthetic plans and trials tables.

The inputs here are synthetic (random motion times and outcomes with a fixed seed) to test the
formatter and the aggregation against an independent pandas computation; they are never results.
"""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from gompst.config import compose_params
from gompst.experiments import figures
from gompst.experiments.cases import Variant, build_cases
from gompst.experiments.evaluate import TRIAL_COLUMNS, evaluation_tasks, trials_table
from gompst.experiments.planning import PLAN_COLUMNS, plans_table
from gompst.experiments.report import (
    PAPER_TABLE1,
    TABLE1_COLUMNS,
    ReportInputError,
    format_latex,
    format_markdown,
    format_vs_paper,
    metrics,
    peak_along,
    speedups,
    summarise,
    to_csv,
    trial_outcomes,
    with_time_ratio,
)

TRAIN = [1.3, 1.5, 1.7, 2.0]


@pytest.fixture(scope="module")
def cases():
    return build_cases(OmegaConf.create(compose_params([])))


def _synthetic(cases, seed=3, infeasible=()):
    rng = np.random.default_rng(seed)
    plan_rows = []
    for p in cases.table_plans + cases.grid_plans:
        ok = p.plan_id not in infeasible
        plan_rows.append(
            {
                "plan_id": p.plan_id,
                "kind": p.kind,
                "method": p.variant.method,
                "h": p.variant.h,
                "d_safe": p.variant.d_safe,
                "mass_kg": p.mass_kg,
                "problem": p.problem,
                "status": "feasible" if ok else "infeasible",
                "feasible": ok,
                "motion_time_s": rng.uniform(1.2, 3.0) if ok else None,
                "compute_time_s": rng.uniform(0.1, 2.0),
                "trajectory": f"data/plans/{p.kind}/{p.plan_id}.npz" if ok else None,
            }
        )
    plans = plans_table(plan_rows, [p.plan_id for p in cases.table_plans + cases.grid_plans])
    trial_rows = []
    for task in evaluation_tasks(cases.evaluations, plans):
        e = task.case
        for i in range(5):
            outcome = rng.choice(["held", "dropped", "collision"], p=[0.6, 0.3, 0.1])
            trial_rows.append(
                {
                    "plan_id": e.plan_id,
                    "method": e.variant.method,
                    "h": e.variant.h,
                    "d_safe": e.variant.d_safe,
                    "mass_kg": e.mass_kg,
                    "problem": e.problem,
                    "trial": i,
                    "seed": e.seed(1),
                    "outcome": outcome,
                    "success": outcome == "held",
                }
            )
    return plans, trials_table(trial_rows)


def test_plans_and_trials_tables_have_their_columns(cases):
    plans, trials = _synthetic(cases)
    assert tuple(plans.columns) == PLAN_COLUMNS
    assert tuple(trials.columns) == TRIAL_COLUMNS
    assert len(trials) == 5 * len(cases.evaluations)


def test_summary_matches_independent_aggregation(cases):
    victim = next(p.plan_id for p in cases.table_plans if p.variant == Variant("gompst", 6, 0.05))
    plans, trials = _synthetic(cases, infeasible={victim})
    table = summarise(cases, plans, trials)
    assert len(table) == len(cases.variants) * len(cases.masses_kg)
    # Independent computation: evaluations joined with plans and trials in pandas.
    ev = pd.DataFrame(
        [
            {"key": e.variant.key, "mass_kg": e.mass_kg, "plan_id": e.plan_id}
            for e in cases.evaluations
        ]
    )
    joined = ev.merge(plans[["plan_id", "feasible", "motion_time_s"]], on="plan_id")
    t = trials.merge(ev, on=["plan_id", "mass_kg"])
    for _, row in table.iterrows():
        key, mass = row["variant"].key, row["mass_kg"]
        sel = t[(t["key"] == key) & np.isclose(t["mass_kg"], mass)]
        assert row["trials"] == len(sel)
        assert row["successes"] == sel["success"].sum()
        assert math.isclose(row["success_rate"], sel["success"].mean())
        j = joined[
            (joined["key"] == key) & np.isclose(joined["mass_kg"], mass) & joined["feasible"]
        ]
        assert math.isclose(row["motion_time_s"], j["motion_time_s"].mean())
    hit = table[table["variant"] == Variant("gompst", 6, 0.05)]
    assert (hit["feasible_plans"] < hit["plans"]).sum() == 1
    assert hit["trials"].min() == 10  # 2 of 3 problems executed at the affected mass
    # J-GOMP: the same three trajectories (one per problem) at every mass.
    jg = table[table["method"] == "jgomp"]
    assert jg["motion_time_s"].nunique() == 1


def test_csv_long_form_columns_and_blanks(cases):
    plans, trials = _synthetic(cases)
    df = pd.read_csv(io.StringIO(to_csv(summarise(cases, plans, trials))), keep_default_na=False)
    assert tuple(df.columns) == TABLE1_COLUMNS
    assert set(df["method"]) == {
        "jgomp",
        "gompfit-unimodal",
        "gompfit-multimodal",
        "uod-toppra",
        "uod-toppra-multimodal",
        "gompst",
    }
    base = df[df["method"] != "gompst"]
    assert (base["h"] == "").all()
    assert (base["d_safe"] == "").all()
    st = df[df["method"] == "gompst"]
    assert set(zip(st["h"].astype(int), st["d_safe"].astype(float), strict=True)) == {
        (1, 0.5),
        (6, 0.05),
        (6, 0.5),
        (6, 0.95),
    }
    assert len(df) == 9 * 4


def test_speedup_definition(cases):
    plans, trials = _synthetic(cases)
    table = summarise(cases, plans, trials)
    sp = speedups(table, cases.headline)
    assert sorted(sp) == [1.3, 1.5, 1.6, 1.7]
    for mass, value in sp.items():
        rows = table[np.isclose(table["mass_kg"], mass)]
        t_st = rows[rows["variant"] == cases.headline]["motion_time_s"].iloc[0]
        t_fit = rows[rows["method"] == "gompfit-multimodal"]["motion_time_s"].iloc[0]
        assert math.isclose(value, 1 - t_st / t_fit)


def test_speedup_reproduces_the_papers_speedup_row(cases):
    """``speedups`` on the paper's own motion times gives the paper's printed Speedup column
    (+16, +30, +36, +58 %, Table 1 of the paper's source), an oracle independent of our code."""
    rows = [
        {"variant": v, "method": v.method, "mass_kg": mass, "motion_time_s": times[1]}
        for v in cases.variants
        if v.key in PAPER_TABLE1
        for mass, times in PAPER_TABLE1[v.key].items()
    ]
    sp = speedups(pd.DataFrame(rows), cases.headline)
    assert {m: round(100 * v) for m, v in sp.items()} == {1.3: 16, 1.5: 30, 1.6: 36, 1.7: 58}


def test_markdown_layout(cases):
    plans, trials = _synthetic(cases)
    table = summarise(cases, plans, trials)
    md = format_markdown(table, cases, TRAIN, title="T")
    lines = [line for line in md.splitlines() if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header[0] == "Mass [kg]"
    assert header[1:6] == [
        "J-GOMP",
        "GOMP-FIT unimodal",
        "GOMP-FIT multimodal",
        "UOD + TOPP-RA",
        "UOD + TOPP-RA multimodal",
    ]
    assert header[8] == "**GOMP-ST (6, 0.50)** †"
    assert header[-1] == "Speedup"
    assert all(line.count("|") == len(header) + 1 for line in lines)
    blocks = [i for i, line in enumerate(lines) if line.startswith("| **")]
    assert [lines[i].split("**")[1] for i in blocks] == [
        "Success rate",
        "Motion time [s]",
        "Motion time / J-GOMP's",
        "Compute time per plan [s]",
    ]
    ratio_rows = lines[blocks[2] + 1 : blocks[3]]
    timed = with_time_ratio(table)
    for r, mass in zip(ratio_rows, [1.3, 1.5, 1.6, 1.7], strict=True):
        sel = timed[np.isclose(timed["mass_kg"], mass) & (timed["method"] == "jgomp")]
        assert sel.iloc[0]["time_ratio_to_jgomp"] == pytest.approx(1.0)
        assert r.split("|")[2].strip() == "1.00×"  # the J-GOMP column
    rows = lines[blocks[1] + 1 : blocks[2]]
    assert [r.split("|")[1].strip() for r in rows] == ["1.3", "1.5", r"1.6\*", "1.7"]
    sp = speedups(table, cases.headline)
    for r, mass in zip(rows, [1.3, 1.5, 1.6, 1.7], strict=True):
        assert r.split("|")[-2].strip() == f"{100 * sp[mass]:+.0f} %"
    rate_row = lines[blocks[0] + 1].split("|")
    sel = table[np.isclose(table["mass_kg"], 1.3)]
    assert rate_row[2].strip() == f"{100 * sel.iloc[0]['success_rate']:.1f} %"
    assert "mass unseen in training" in md


def test_markdown_marks_missing_plans(cases):
    victims = {p.plan_id for p in cases.table_plans if p.variant.method == "gompfit-multimodal"}
    plans, trials = _synthetic(cases, infeasible=victims)
    table = summarise(cases, plans, trials)
    md = format_markdown(table, cases, TRAIN)
    assert "n/a" in md
    assert "3 of 3 plans infeasible" in md
    assert speedups(table, cases.headline) == {}
    m = metrics(table, cases, plans)
    assert m["headline"]["speedup_vs_multimodal"] is None
    assert m["methods"]["gompfit-multimodal"]["success_rate"] is None
    json.dumps(m, allow_nan=False)  # strict JSON: no NaN


def test_latex_layout(cases):
    plans, trials = _synthetic(cases)
    tex = format_latex(summarise(cases, plans, trials), cases, TRAIN)
    assert tex.count(r"\begin{tabular}") == tex.count(r"\end{tabular}") == 1
    assert r"\toprule" in tex
    assert r"\bottomrule" in tex
    body = [line for line in tex.splitlines() if line.endswith(r"\\") and "multicolumn" not in line]
    n_cols = len(cases.variants) + 2
    assert all(line.count("&") == n_cols - 1 for line in body[1:])
    assert "1.6*" in tex
    assert r"\%" in tex
    assert r"\cmidrule" in tex


def test_metrics_are_consistent(cases):
    plans, trials = _synthetic(cases)
    table = summarise(cases, plans, trials)
    m = metrics(table, cases, plans)
    head = table[table["variant"] == cases.headline]
    assert m["headline"]["h"] == 6
    assert m["headline"]["d_safe"] == 0.5
    assert math.isclose(
        m["headline"]["success_rate"], head["successes"].sum() / head["trials"].sum()
    )
    assert m["trials"] == len(trials)
    assert m["plans"] == {"total": len(cases.table_plans), "feasible": len(cases.table_plans)}
    assert set(m["methods"]) == {v.key for v in cases.variants}
    sp = list(speedups(table, cases.headline).values())
    assert math.isclose(m["headline"]["speedup_vs_multimodal"], float(np.mean(sp)))


def test_missing_plan_rows_are_a_clear_error(cases):
    plans, trials = _synthetic(cases)
    with pytest.raises(ReportInputError, match="no row for plan"):
        summarise(cases, plans.iloc[5:], trials)
    with pytest.raises(ReportInputError, match="trials table: missing column"):
        summarise(cases, plans, trials.drop(columns=["success"]))
    with pytest.raises(KeyError, match="another configuration"):
        evaluation_tasks(cases.evaluations, plans.iloc[5:])


def test_figures_write_small_pngs(cases, tmp_path):
    plans, trials = _synthetic(cases)
    table = summarise(cases, plans, trials)
    table["label"] = table["variant"].map(lambda v: v.label)
    grid = plans[plans["kind"] == "grid"]
    figures.suction_grid(grid, TRAIN, tmp_path / "grid.png")
    figures.success_vs_time(table, tmp_path / "scatter.png")
    t = np.arange(50) * 0.024
    s = np.stack([np.sin(t), np.cos(t), -9.81 + t], axis=1)
    curve = figures.ExampleCurve("x", t, s, 1 / (1 + np.exp(-t)))
    figures.example_boundary([curve], 0.5, "example", tmp_path / "example.png")
    for name in ("grid.png", "scatter.png", "example.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert 5_000 < len(data) < 300_000
    m = figures.grid_matrix(grid)
    assert m.shape == (10, 11)
    assert np.isfinite(m.to_numpy()).all()


def test_stage_times_parsed_from_dvc_output():
    from gompst.experiments.timing import parse_stage_times

    out = [
        (0.0, ""),
        (0.5, "Stage 'collect' didn't change, skipping"),
        (1.0, "Running stage 'plan':"),
        (1.1, "> python stages/plan.py --kind table"),
        (61.0, "Updating lock file 'dvc.lock'"),
        (61.5, "Running stage 'evaluate':"),
        (100.0, "Updating lock file 'dvc.lock'"),
        (100.2, "Running stage 'report':"),
        (110.2, ""),
    ]
    times = parse_stage_times(out)
    assert times["stages"] == [
        {"stage": "collect", "wall_time_s": None, "skipped": True},
        {"stage": "plan", "wall_time_s": 60.0, "skipped": False},
        {"stage": "evaluate", "wall_time_s": 38.5, "skipped": False},
        {"stage": "report", "wall_time_s": 10.0, "skipped": False},
    ]
    assert times["total_s"] == 110.2
    from gompst.experiments.report import stage_times_markdown

    md = stage_times_markdown(times)
    assert "| `plan` | 60.0 |" in md
    assert "skipped" in md
    assert "**110.2**" in md


def test_readme_blocks_are_replaced_and_the_rest_kept():
    from gompst.experiments.report import replace_block

    text = "intro\n<!-- BEGIN table1 -->\nold\n<!-- END table1 -->\ndiscussion\n"
    new = replace_block(text, "table1", "| a |\n")
    assert new == "intro\n<!-- BEGIN table1 -->\n| a |\n<!-- END table1 -->\ndiscussion\n"
    assert replace_block(new, "table1", "| a |") == new  # idempotent
    with pytest.raises(ValueError, match="stage-times"):
        replace_block(text, "stage-times", "x")


def test_table_beside_the_paper_shows_both_values(cases):
    plans, trials = _synthetic(cases)
    table = summarise(cases, plans, trials)
    md = format_vs_paper(table, cases, "vs paper")
    assert "### vs paper" in md
    # the paper's multimodal GOMP-FIT at 1.7 kg: 100 % and 4.459 / 1.355 = 3.29x J-GOMP
    assert "/ 100.0 %" in md
    assert "/ 3.29×" in md
    timed = with_time_ratio(table)
    ours = timed[(timed["method"] == "gompfit-multimodal") & np.isclose(timed["mass_kg"], 1.7)]
    assert f"{ours.iloc[0]['time_ratio_to_jgomp']:.2f}× / 3.29×" in md


def test_paper_table_matches_the_papers_source():
    """PAPER_TABLE1 was transcribed from the paper's LaTeX table; check it against the source
    when the paper is beside the repository (shared/paper), cell by cell."""
    import re

    from gompst.config import REPO_ROOT
    from gompst.experiments.report import PAPER_TABLE1

    tex = REPO_ROOT.parent / "shared" / "paper" / "gomp-st-paper.tex"
    if not tex.is_file():
        pytest.skip(f"{tex} not present")
    text = tex.read_text(encoding="utf-8")
    end = text.index("\\label{tab:experiments}")
    body = text[text.rindex("\\begin{tabular}", 0, end) : end]
    order = ["jgomp", "gompfit-unimodal", "gompfit-multimodal", "gompst-h1-d0.50",
             "gompst-h6-d0.05", "gompst-h6-d0.50", "gompst-h6-d0.95"]  # fmt: skip
    rows = re.findall(r"^\s*(1\.[3567])\S*\s*&(.*?)\\\\", body, flags=re.M)
    assert len(rows) == 8, rows
    for k, (mass, cells) in enumerate(rows):
        values = [float(v) for v in re.findall(r"(\d+\.\d+|\d+)\\?,?\\?%?", _strip(cells))][:7]
        for key, value in zip(order, values, strict=True):
            rate, time = PAPER_TABLE1[key][float(mass)]
            assert value == pytest.approx(rate if k < 4 else time), (mass, key)


def _strip(cells: str) -> str:
    import re

    cells = re.sub(r"\\color\{\w+\}|\\bf|\\phantom\{\*\}", "", cells)
    return cells.replace("\\,\\%", "").replace("*", "")


def test_trial_outcomes_count_every_trial_once(cases):
    _, trials = _synthetic(cases)
    rng = np.random.default_rng(4)
    dropped = trials["outcome"] == "dropped"
    trials.loc[dropped, "t_fail_s"] = rng.uniform(0.05, 0.5, int(dropped.sum()))
    trials = pd.concat(
        [trials, pd.DataFrame([{**trials.iloc[0].to_dict(), "trial": -1, "outcome": "error"}])]
    )
    out = trial_outcomes(trials)
    ran = trials[trials["trial"] >= 0]
    assert out["trials"] == len(ran) == out["held"] + out["failed"]
    assert out["errors"] == 1
    assert out["failed"] == sum(v for k, v in out.items() if k in {"dropped", "collision"})
    drops = ran[ran["outcome"] == "dropped"]["t_fail_s"].astype(float)
    assert out["median_drop_time_s"] == pytest.approx(float(np.median(drops)))


def test_peak_along_serves_mass_free_plans_to_every_mass():
    plans = pd.DataFrame(
        [
            {
                "method": "jgomp",
                "h": None,
                "d_safe": None,
                "problem": "p",
                "mass_kg": None,
                "feasible": True,
                "trajectory": "j",
            },
            {
                "method": "gompst",
                "h": 6,
                "d_safe": 0.5,
                "problem": "p",
                "mass_kg": 1.3,
                "feasible": True,
                "trajectory": "s13",
            },
            {
                "method": "gompst",
                "h": 6,
                "d_safe": 0.05,
                "problem": "p",
                "mass_kg": 1.3,
                "feasible": True,
                "trajectory": "other",
            },
            {
                "method": "gompst",
                "h": 6,
                "d_safe": 0.5,
                "problem": "q",
                "mass_kg": 1.3,
                "feasible": False,
                "trajectory": None,
            },
        ]
    )
    seen = []

    def evaluate(trajectory, mass):
        seen.append((trajectory, mass))
        return np.array([0.0, mass + (10.0 if trajectory == "other" else 0.0), 0.5])

    assert peak_along(plans, Variant("jgomp"), [1.3, 1.5], evaluate) == {
        "p": {"1.3": 1.3, "1.5": 1.5}
    }
    head = Variant("gompst", 6, 0.5)
    assert peak_along(plans, head, [1.3, 1.5], evaluate) == {"p": {"1.3": 1.3}}
    assert ("other", 1.3) not in seen
