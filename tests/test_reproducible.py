"""Bit-identical stage outputs whatever the number of worker processes.

The collect, plan and evaluate stages fan their cases out over spawned workers
(:mod:`gompst.experiments.batch`, :func:`gompst.data.collect.collect`). Each case carries its own
seed and builds its own state, so the outputs must be the same bytes with one in-process worker
and with two spawned ones (only measured times may differ). These run the real virtual cell and
planner on a few cases of the paper regime; docs/reproducibility.md says what else can make two
runs differ (the CPU's math kernels) and how far.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from gompst.cell.collection import CellLift
from gompst.config import REPO_ROOT, load_params, settings
from gompst.data.collect import CollectConfig, collect
from gompst.experiments.cases import build_cases
from gompst.experiments.evaluate import evaluate_all, evaluation_tasks
from gompst.experiments.planning import plan_all

TIMES = {"wall_s", "compute_time_s"}


@pytest.fixture(scope="module")
def cfg():
    return load_params(regime="paper")


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def test_collection_is_byte_identical_with_one_or_two_workers(cfg, tmp_path):
    base = settings(cfg, "collect", CollectConfig)
    tables, files = [], []
    for workers in (1, 2):
        small = CollectConfig(
            **{
                **base.__dict__,
                "masses_kg": (1.3, 1.7),
                "grasp_angles_deg": (0.0,),
                "n_a": 3,
                "n_j": 3,
                "passes": 1,
                "max_lifts_per_walk": 4,
                "workers": workers,
            }
        )
        raw = tmp_path / f"w{workers}"
        lifts_fn = CellLift(OmegaConf.to_container(cfg, resolve=True))
        tables.append(collect(small, raw, lifts_fn, progress=False))
        files.append(_files(raw))
    cols = [c for c in tables[0].columns if c not in TIMES]
    pd.testing.assert_frame_equal(tables[0][cols], tables[1][cols])
    assert len(tables[0]) >= 4
    assert files[0].keys() == files[1].keys()
    differing = [name for name in files[0] if files[0][name] != files[1][name]]
    assert differing == []


def _trajectory_content(path: str) -> tuple[dict[str, np.ndarray], dict]:
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "metadata"}
        meta = json.loads(str(z["metadata"]))
    return arrays, {k: v for k, v in meta.items() if k not in TIMES}


def test_plans_and_trials_are_identical_whatever_the_worker_count(cfg, tmp_path):
    # GOMP-FIT's models file from the committed results (the analytic stage's output is a DVC
    # output under data/, absent from a fresh clone; the results copy is the same file)
    analytic = tmp_path / "analytic"
    analytic.mkdir()
    shutil.copy(REPO_ROOT / "results" / "paper" / "models" / "analytic.json", analytic)
    cfg = OmegaConf.merge(cfg, {"paths": {"analytic": str(analytic)}})
    cases = build_cases(cfg)
    # baselines whose models are committed files (results/): J-GOMP on one problem, multimodal
    # GOMP-FIT on two problems at two masses; each executed at two masses
    wanted = {
        ("jgomp", "transport_0.8m", None),
        ("gompfit-multimodal", "transport_0.8m", 1.3),
        ("gompfit-multimodal", "transport_1.0m", 1.7),
    }
    chosen = [c for c in cases.table_plans if (c.variant.method, c.problem, c.mass_kg) in wanted]
    assert len(chosen) == 3
    plans, trials = [], []
    # Two and three spawned workers: fresh processes with different chunkings. (One in-process
    # worker is not compared here: a process that planned other problems before, e.g. after
    # tests/planner/test_random_problems.py, was seen to differ in the last bit of a plan;
    # docs/reproducibility.md.)
    for workers in (2, 3):
        out = tmp_path / f"plans{workers}"
        table = plan_all(chosen, cfg, out, out, geometry_mass_kg=1.5, workers=workers)
        assert table["feasible"].all(), table["reason"].tolist()
        plans.append(table)
        evaluations = [
            e
            for e in cases.evaluations
            if e.plan_id in set(table["plan_id"]) and e.mass_kg in (1.3, 1.7)
        ]
        tasks = evaluation_tasks(evaluations, table)
        trials.append(evaluate_all(tasks, cfg, trials=1, base_seed=7, workers=workers))
    cols = [c for c in plans[0].columns if c not in TIMES | {"trajectory"}]
    pd.testing.assert_frame_equal(plans[0][cols], plans[1][cols])
    for a, b in zip(plans[0]["trajectory"], plans[1]["trajectory"], strict=True):
        arrays_a, meta_a = _trajectory_content(a)
        arrays_b, meta_b = _trajectory_content(b)
        assert meta_a == meta_b
        for key, value in arrays_a.items():
            assert value.tobytes() == arrays_b[key].tobytes(), (a, key)
    assert len(trials[0]) == len(evaluations) == 4
    pd.testing.assert_frame_equal(trials[0], trials[1])
    assert trials[0].to_csv(index=False) == trials[1].to_csv(index=False)
