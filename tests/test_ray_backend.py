"""The Ray backend of the batch seam (gompst.parallel): same bytes as the local process pool,
no case lost when a worker dies, clear errors for an unreachable or unfit cluster.

One local Ray instance (``ray.init(num_cpus=2)``) is shared by the module's tests; the module is
skipped when the optional extra is not installed (``make test`` installs it).
"""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from gompst.config import ConfigError, compose_params, regime_view
from gompst.parallel import Backend, RaySettings, backend_from_config, run_chunks

ray = pytest.importorskip(
    "ray", reason="the Ray backend needs the optional extra: pip install -e '.[ray]'"
)
cloudpickle = pytest.importorskip("ray.cloudpickle")

from gompst.parallel.raycluster import (  # noqa: E402 (after the skip)
    ClusterError,
    NodeReport,
    check_cluster,
    cluster_problems,
    node_reports,
)

# This module's job functions run on Ray workers, which cannot import the tests: ship them by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])

RAY = RaySettings(address="auto", max_workers=None, max_retries=1, runtime_env={})


@pytest.fixture(scope="module")
def ray_instance():
    ray.init(address="local", num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield
    ray.shutdown()


def _params(backend: str) -> dict:
    """The tiny experiment (paper regime) on every problem and two masses, J-GOMP and the headline
    GOMP-ST (whose model file does not exist here: error rows); three lifts per walk."""
    cfg = OmegaConf.to_container(regime_view(compose_params(["experiment=tiny"]), "paper"))
    cfg["experiment"].update(
        backend=backend,
        problems=["transport_0.8m", "transport_0.9m", "transport_1.0m"],
        masses_kg=[1.3, 1.7],
        baselines=["jgomp"],
        gompst_variants=[],
    )
    cfg["collect"].update(max_lifts_per_walk=3, workers=2)
    return cfg


def _run_tiny(backend: str, root: Path) -> dict:
    """Collect, plan and evaluate with ``backend``; the tables and the written folders."""
    from gompst.cell.collection import CellLift
    from gompst.config import settings
    from gompst.data.collect import CollectConfig, collect
    from gompst.experiments.cases import build_cases
    from gompst.experiments.evaluate import evaluate_all, evaluation_tasks
    from gompst.experiments.planning import plan_all

    params = _params(backend)
    # GOMP-ST's model is looked up in an empty folder, so its plans are error rows whether or not
    # this checkout holds the pipeline's models under data/
    params["paths"]["models"] = str(root.parent / "no-models")  # the same for both backends
    cfg = OmegaConf.create(params)
    collect_cfg = settings(cfg, "collect", CollectConfig)
    lifts = collect(collect_cfg, root / "raw", CellLift(params), False, backend_from_config(cfg, 2))
    cases = build_cases(cfg)
    plans = plan_all(cases.table_plans, cfg, root / "plans", root / "plans", 1.7, workers=2)
    tasks = evaluation_tasks(cases.evaluations, plans)
    trials = evaluate_all(tasks, cfg, trials=2, base_seed=11, workers=2)
    return {"lifts": lifts, "plans": plans, "trials": trials}


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _trajectory(path: Path) -> dict:
    """A trajectory file's arrays as bytes, its metadata without the measured compute time."""
    with np.load(path) as data:
        out = {k: data[k].tobytes() for k in data.files if k != "metadata"}
        meta = json.loads(str(data["metadata"]))
    assert meta.pop("compute_time_s") > 0
    return {**out, "metadata": meta}


def test_local_and_ray_give_the_same_bytes(ray_instance, tmp_path):
    local = _run_tiny("local", tmp_path / "local")
    on_ray = _run_tiny("ray", tmp_path / "ray")
    # raw logs: every file of every lift folder, byte for byte
    raw_local, raw_ray = _files(tmp_path / "local" / "raw"), _files(tmp_path / "ray" / "raw")
    assert len(local["lifts"]) >= 8
    assert raw_local.keys() == raw_ray.keys()
    assert [name for name in raw_local if raw_local[name] != raw_ray[name]] == []
    # lift table: identical but for the measured wall time of each lift
    cols = [c for c in local["lifts"].columns if c != "wall_s"]
    assert local["lifts"][cols].to_csv() == on_ray["lifts"][cols].to_csv()
    # plans table and trajectory files: identical but for the measured compute time
    plans = local["plans"]
    jgomp = plans["method"] == "jgomp"
    assert plans.loc[jgomp, "feasible"].all(), plans["reason"].tolist()
    assert (plans.loc[~jgomp, "status"] == "error").all()  # a case that raises is a row
    assert plans.loc[~jgomp, "reason"].str.contains("model file").all()
    cols = [c for c in plans.columns if c not in ("compute_time_s", "trajectory")]
    assert plans[cols].to_csv() == on_ray["plans"][cols].to_csv()
    for name in plans.loc[jgomp, "plan_id"]:
        a = _trajectory(tmp_path / "local" / "plans" / f"{name}.npz")
        b = _trajectory(tmp_path / "ray" / "plans" / f"{name}.npz")
        assert a.keys() == b.keys()
        assert [key for key in a if a[key] != b[key]] == [], name
    # trials table (evaluated from each backend's own trajectories): byte for byte
    assert len(local["trials"]) == 2 * 2 * int(jgomp.sum())
    assert local["trials"].to_csv() == on_ray["trials"].to_csv()


def _count_and_die(marker_dir: str, cases: list[int]) -> list[dict]:
    """Record each run of a case; case 3 kills its worker the first time, case 7 every time."""
    rows = []
    for case in cases:
        Path(marker_dir, f"{case}.{os.getpid()}.{len(os.listdir(marker_dir))}").touch()
        first_time = not Path(marker_dir, "3.killed").exists()
        if case == 7 or (case == 3 and first_time):
            if case == 3:
                Path(marker_dir, "3.killed").touch()
            os.kill(os.getpid(), signal.SIGKILL)
        rows.append({"case": case, "pid": os.getpid()})
    return rows


def test_a_dying_worker_loses_no_finished_case(ray_instance, tmp_path):
    def report(cases, exc):
        return [{"case": c, "error": type(exc).__name__} for c in cases]

    rows = run_chunks(
        _count_and_die,
        str(tmp_path),
        list(range(10)),
        backend=Backend("ray", 1, RAY),
        on_chunk_error=report,
        progress=False,
    )
    assert sorted(r["case"] for r in rows) == list(range(10))  # each case exactly once
    errors = [r for r in rows if "error" in r]
    assert [r["case"] for r in errors] == [7]  # killed its worker max_retries + 1 times
    assert errors[0]["error"] == "ActorDiedError"
    runs = [p.name.split(".")[0] for p in tmp_path.iterdir() if not p.name.endswith("killed")]
    # a finished case ran once; the one killed once ran twice; the one that always kills, twice
    assert {c: runs.count(str(c)) for c in range(10)} == {
        **{c: 1 for c in range(10)},
        3: 2,
        7: 2,
    }
    assert len({r["pid"] for r in rows if "pid" in r}) >= 2  # replaced workers did the rest


def test_a_dying_worker_without_a_report_fails_the_batch(ray_instance, tmp_path):
    settings = RaySettings("auto", 1, 0, {})
    with pytest.raises(ray.exceptions.RayActorError):
        run_chunks(_count_and_die, str(tmp_path), [7], backend=Backend("ray", 1, settings))


def _touch(marker_dir: str, cases: list[int]) -> list[dict]:
    for case in cases:
        Path(marker_dir, str(case)).touch()
    return [{"case": c} for c in cases]


def test_unreachable_address_names_the_setting_before_any_work(tmp_path):
    with pytest.raises(ClusterError, match=r"ray\.address.*127\.0\.0\.1:9"):
        run_chunks(
            _touch,
            str(tmp_path),
            [1, 2],
            backend=Backend("ray", 1, RaySettings("127.0.0.1:9", None, 1, {})),
        )
    assert list(tmp_path.iterdir()) == []


def test_cluster_check_names_nodes_versions_and_folders(ray_instance, tmp_path):
    import gompst

    reports = node_reports([str(tmp_path), str(tmp_path / "absent")])
    assert len(reports) == 1
    assert reports[0].versions == {"gompst": gompst.__version__, "ray": ray.__version__}
    assert reports[0].missing_paths == (str(tmp_path / "absent"),)
    with pytest.raises(ClusterError, match=r"does not see .*absent"):
        check_cluster([str(tmp_path / "absent")])
    check_cluster([str(tmp_path)])
    stale = [
        NodeReport("10.0.0.7", {"gompst": None, "ray": "2.61.0"}, ()),
        NodeReport("10.0.0.8", {"gompst": "0.0.9", "ray": "2.61.0"}, ()),
    ]
    problems = cluster_problems(stale, {"gompst": "0.1.0", "ray": "2.61.0"})
    assert problems == [
        "node 10.0.0.7: gompst is not installed, this driver has 0.1.0",
        "node 10.0.0.8: gompst is 0.0.9, this driver has 0.1.0",
    ]


def test_backend_settings_come_from_config():
    cfg = OmegaConf.create(_params("ray"))
    backend = backend_from_config(cfg, 2)
    assert backend.kind == "ray"
    assert backend.ray.address == "auto"
    assert backend_from_config(OmegaConf.create(_params("local")), 3) == Backend("local", 3)
    with pytest.raises(ConfigError, match=r"experiment\.backend"):
        backend_from_config(OmegaConf.create(_params("dask")), 2)
    bad = _params("ray")
    bad["ray"]["address"] = "headnode"
    with pytest.raises(ConfigError, match=r"'ray'.*'address'"):
        backend_from_config(OmegaConf.create(bad), 2)
