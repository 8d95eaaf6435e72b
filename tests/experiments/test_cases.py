"""Case generation of the experiment: Table 1's columns, plans, evaluations and the grid."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from gompst.config import REPO_ROOT, ConfigError, compose_params, regime_view
from gompst.experiments.cases import (
    EvalCase,
    Variant,
    build_cases,
    model_path,
    problem_path,
    table_variants,
)


@pytest.fixture(scope="module")
def paper() -> dict:
    """The paper experiment as its headline regime sees it (its cell at ``cell``)."""
    from omegaconf import OmegaConf

    return OmegaConf.to_container(regime_view(compose_params([])))


def _cfg(params: dict, **edits):
    params = copy.deepcopy(params)
    for key, value in edits.items():
        node = params
        *parents, leaf = key.split("__")
        for p in parents:
            node = node[p]
        node[leaf] = value
    return OmegaConf.create(params)


def test_paper_columns_are_table1(paper):
    variants, headline = table_variants(OmegaConf.create(paper))
    assert [v.label for v in variants] == [
        "J-GOMP",
        "GOMP-FIT unimodal",
        "GOMP-FIT multimodal",
        "UOD + TOPP-RA",
        "UOD + TOPP-RA multimodal",
        "GOMP-ST (1, 0.50)",
        "GOMP-ST (6, 0.05)",
        "GOMP-ST (6, 0.50)",
        "GOMP-ST (6, 0.95)",
    ]
    assert headline == Variant("gompst", 6, 0.5)


def test_paper_cases_counts_and_sharing(paper):
    cases = build_cases(OmegaConf.create(paper))
    assert cases.masses_kg == (1.3, 1.5, 1.6, 1.7)
    assert len(cases.problems) == 3
    # 9 columns x 4 masses x 3 problems executions; J-GOMP and uod-toppra are planned once per
    # problem.
    assert len(cases.evaluations) == 9 * 4 * 3
    assert len(cases.table_plans) == 2 * 3 + 7 * 4 * 3
    ids = [p.plan_id for p in cases.table_plans]
    assert len(set(ids)) == len(ids)
    jgomp = [p for p in cases.table_plans if p.variant.method in ("jgomp", "uod-toppra")]
    assert all(p.mass_kg is None for p in jgomp)
    # Every evaluation points at an existing plan of the same variant and problem, and each
    # mass-dependent plan is executed with exactly the mass it was planned for.
    by_id = {p.plan_id: p for p in cases.table_plans}
    for e in cases.evaluations:
        plan = by_id[e.plan_id]
        assert plan.variant == e.variant
        assert plan.problem == e.problem
        assert plan.mass_kg is None or plan.mass_kg == e.mass_kg
    # Grid: 10 d_safe x 11 masses on one problem, all GOMP-ST h=6.
    assert len(cases.grid_plans) == 10 * 11
    assert {p.variant.h for p in cases.grid_plans} == {6}
    assert len({p.plan_id for p in cases.grid_plans}) == len(cases.grid_plans)
    assert all(p.kind == "grid" for p in cases.grid_plans)


def test_headline_ablation_adds_a_column_only(paper):
    base = build_cases(OmegaConf.create(paper))
    ablated = build_cases(_cfg(paper, planner__d_safe=0.8))
    assert ablated.headline == Variant("gompst", 6, 0.8)
    assert set(ablated.variants) - set(base.variants) == {Variant("gompst", 6, 0.8)}
    # The existing cases are unchanged, and so are their seeds.
    assert set(base.evaluations) <= set(ablated.evaluations)
    # A listed headline is not duplicated.
    same = build_cases(_cfg(paper, planner__d_safe=0.95))
    assert len(same.variants) == len(base.variants)
    h1 = build_cases(_cfg(paper, planner__h=1))
    assert h1.headline == Variant("gompst", 1, 0.5)
    assert len(h1.variants) == len(base.variants)


def test_tiny_experiment_is_small():
    cases = build_cases(OmegaConf.create(compose_params(["experiment=tiny"])))
    assert len(cases.evaluations) <= 8
    assert len(cases.grid_plans) <= 4
    assert [v.method for v in cases.variants] == [
        "jgomp",
        "gompfit-unimodal",
        "gompfit-multimodal",
        "uod-toppra",
        "uod-toppra-multimodal",
        "gompst",
    ]


def test_seeds_are_stable_distinct_and_order_independent():
    rng = np.random.default_rng(7)
    cases = [
        EvalCase(Variant("gompst", 6, float(d)), f"p{p}", float(m), "x")
        for d in rng.uniform(0.05, 0.95, 5).round(2)
        for p in range(3)
        for m in (1.3, 1.5, 1.6, 1.7)
    ]
    seeds = [c.seed(20230601) for c in cases]
    assert len(set(seeds)) == len(seeds)
    assert all(0 <= s < 2**63 for s in seeds)
    shuffled = [cases[i] for i in rng.permutation(len(cases))]
    assert {c: c.seed(20230601) for c in shuffled} == dict(zip(cases, seeds, strict=True))
    assert cases[0].seed(1) != cases[0].seed(2)
    # Fixed value: the seed is part of the experiment's definition and must never change
    # silently between versions (that would change every trial); it ignores the plan file.
    case = EvalCase(Variant("jgomp"), "transport_0.8m", 1.3, "x")
    assert case.seed(20230601) == 1004247592447680164
    assert EvalCase(Variant("jgomp"), "transport_0.8m", 1.3, "y").seed(20230601) == case.seed(
        20230601
    )


@pytest.mark.parametrize(
    ("edits", "message"),
    [
        ({"experiment__baselines": ["jgomp", "rrt"]}, r"experiment\.baselines\[1\]"),
        ({"experiment__baselines": ["jgomp", "jgomp"]}, "duplicates"),
        ({"experiment__gompst_variants": [{"h": 6}]}, r"gompst_variants\[0\]"),
        ({"experiment__gompst_variants": [{"h": 0, "d_safe": 0.5}]}, "'h' must be >= 1"),
        ({"experiment__gompst_variants": [{"h": 6, "d_safe": 1.5}]}, "d_safe"),
        ({"experiment__gompst_variants": [{"h": "6", "d_safe": 0.5}]}, r"\[0\]\.h"),
        ({"experiment__masses_kg": []}, "experiment.masses_kg' must not be empty"),
        ({"experiment__masses_kg": [1.3, -1.0]}, r"masses_kg\[1\]' must be > 0"),
        ({"experiment__masses_kg": [1.3, 1.3]}, "duplicate"),
        ({"experiment__problems": []}, "experiment.problems"),
        ({"experiment__grid__d_safe": [0.5, 1.0]}, "grid.d_safe"),
        ({"planner__d_safe": 2.0}, "planner.d_safe"),
        ({"planner__h": 0}, "planner.h"),
    ],
)
def test_bad_experiment_config_names_the_key(paper, edits, message):
    with pytest.raises(ConfigError, match=message):
        build_cases(_cfg(paper, **edits))


def test_missing_key_is_named(paper):
    params = copy.deepcopy(paper)
    del params["experiment"]["grid"]
    with pytest.raises(ConfigError, match=r"experiment\.grid\.h"):
        build_cases(OmegaConf.create(params))


def test_paths_follow_params(paper):
    cfg = OmegaConf.create(paper)
    assert problem_path(cfg, "transport_0.8m") == Path("conf/problem/files/transport_0.8m.yaml")
    assert model_path(cfg, Variant("jgomp")) is None
    assert model_path(cfg, Variant("gompst", 1, 0.5)).parts[-2] == "h1"
    assert str(model_path(cfg, Variant("gompfit-multimodal"))).startswith(
        paper["paths"]["analytic"]
    )
    case = build_cases(cfg).table_plans[0]
    assert case.trajectory_path("data/plans") == Path("data/plans/table") / f"{case.plan_id}.npz"
    assert REPO_ROOT.joinpath("conf", "experiment", "paper.yaml").is_file()


def test_chunked_round_robin_keeps_every_item_once():
    from gompst.experiments.batch import chunked

    items = list(range(23))
    for n in (1, 2, 5, 23, 40):
        chunks = chunked(items, n)
        assert len(chunks) == min(n, len(items))
        assert sorted(x for c in chunks for x in c) == items
        assert max(map(len, chunks)) - min(map(len, chunks)) <= 1
    with pytest.raises(ValueError, match="n_chunks"):
        chunked(items, 0)


def test_failed_plan_is_a_row_not_a_crash(paper, tmp_path):
    from gompst.experiments.planning import PLAN_COLUMNS, plan_all

    cfg = _cfg(paper, paths__problems=str(tmp_path / "nowhere"))
    cases = build_cases(cfg).table_plans[:2]
    table = plan_all(cases, cfg, tmp_path / "w", tmp_path / "f", 1.7, workers=1)
    assert tuple(table.columns) == PLAN_COLUMNS
    assert list(table["plan_id"]) == [c.plan_id for c in cases]
    assert (table["status"] == "error").all()
    assert not table["feasible"].any()
    assert table["reason"].str.contains("nowhere").all()


def test_one_jgomp_case_plans_and_executes(paper, tmp_path):
    """Real planner and cell on one case: the table rows are consistent and seeded."""
    from gompst.experiments.evaluate import TRIAL_COLUMNS, evaluate_all, evaluation_tasks
    from gompst.experiments.planning import plan_all
    from gompst.planner.trajectory import Trajectory

    cfg = _cfg(
        paper,
        experiment__problems=["transport_0.8m"],
        experiment__masses_kg=[1.5],
        experiment__baselines=["jgomp"],
        experiment__gompst_variants=[],
    )
    if not problem_path(cfg, "transport_0.8m").is_file():
        pytest.skip("problem files not generated yet")
    cases = build_cases(cfg)
    jgomp = [p for p in cases.table_plans if p.variant.method in ("jgomp", "uod-toppra")]
    plans = plan_all(jgomp, cfg, tmp_path, tmp_path, 1.5, workers=1)
    row = plans.iloc[0]
    assert row["status"] == "feasible", row["reason"]
    traj = Trajectory.load(row["trajectory"])
    assert traj.metadata["plan_id"] == row["plan_id"]
    assert math.isclose(row["motion_time_s"], traj.motion_time_s)
    evals = [e for e in cases.evaluations if e.variant.method == "jgomp"]
    tasks = evaluation_tasks(evals, plans)
    first = evaluate_all(tasks, cfg, trials=2, base_seed=11, workers=1)
    again = evaluate_all(tasks, cfg, trials=2, base_seed=11, workers=1)
    assert tuple(first.columns) == TRIAL_COLUMNS
    assert list(first["trial"]) == [0, 1]
    assert set(first["outcome"]) <= {"held", "dropped", "collision", "torque_saturation"}
    assert (first["success"] == (first["outcome"] == "held")).all()
    pd.testing.assert_frame_equal(first, again)


def _crashing_worker(context, chunk):
    """A worker whose process dies on the item ``context`` (as a segfaulting simulator would)."""
    import os

    if context in chunk:
        os._exit(3)
    return [{"item": x} for x in chunk]


def test_a_dying_worker_becomes_error_rows():
    from gompst.experiments.batch import run_chunks

    def errors(chunk, exc):
        return [{"item": x, "error": type(exc).__name__} for x in chunk]

    rows = run_chunks(_crashing_worker, 5, list(range(8)), 2, 2, on_chunk_error=errors)
    assert sorted(r["item"] for r in rows) == list(range(8))
    failed = [r for r in rows if "error" in r]
    assert any(r["item"] == 5 for r in failed)
    assert {r["error"] for r in failed} == {"BrokenProcessPool"}
