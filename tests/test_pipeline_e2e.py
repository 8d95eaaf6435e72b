"""The CI end-to-end check: the whole DVC chain at tiny scale, and committed results vs dvc.lock.

``test_tiny_pipeline_runs_end_to_end`` copies the repository's tracked pipeline files (``conf/``,
``stages/``, ``src/``, ``dvc.yaml``) into a temporary directory, composes ``params.yaml`` with
``experiment=tiny``, runs ``git init`` + ``dvc init`` + ``dvc repro report`` there and checks
that every stage ran and that the outputs are sane. It runs in the default suite: it is the CI
end-to-end check.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml
from omegaconf import OmegaConf

from gompst.config import REPO_ROOT, compose_params
from gompst.experiments.timing import timed_repro

# Every stage of the chain; `train` and `select_model` are matrix/foreach stages (`train@...`).
REQUIRED_STAGES = (
    "collect",
    "ingest",
    "label",
    "train",
    "select_model",
    "analytic",
    "plan",
    "plan_grid",
    "evaluate",
    "report",
    "cell_targets",
    "media",
)
COPIED = ("conf", "stages", "src", "dvc.yaml")
TABLE1_COLUMNS = [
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
]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _stages_in(dvc_yaml: Path) -> set[str]:
    return set((yaml.safe_load(dvc_yaml.read_text()) or {}).get("stages") or {})


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float) -> str:
    proc = subprocess.run(
        cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    if proc.returncode != 0:
        raise AssertionError(
            f"{' '.join(cmd)} failed ({proc.returncode})\n--- stdout\n{proc.stdout[-4000:]}"
            f"\n--- stderr\n{proc.stderr[-8000:]}"
        )
    return proc.stdout


def test_tiny_pipeline_runs_end_to_end(tmp_path: Path):
    missing = [s for s in REQUIRED_STAGES if s not in _stages_in(REPO_ROOT / "dvc.yaml")]
    assert not missing, f"stages missing from dvc.yaml: {', '.join(missing)}"
    work = tmp_path / "repo"
    work.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    for name in COPIED:
        src = REPO_ROOT / name
        if src.is_dir():
            shutil.copytree(src, work / name, ignore=ignore)
        else:
            shutil.copy2(src, work / name)
    # Compose from the copied conf/ (not the live one, which may change while the test runs).
    composed = OmegaConf.to_yaml(
        OmegaConf.create(compose_params(["experiment=tiny"], work / "conf"))
    )
    (work / "params.yaml").write_text(composed)
    bin_dir = str(Path(sys.executable).parent)
    env = {
        **os.environ,
        "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""),
        # The stages import the copied library: a consistent snapshot of the code under test.
        "PYTHONPATH": str(work / "src"),
        "DVC_NO_ANALYTICS": "1",
        "MPLBACKEND": "Agg",
        "GIT_AUTHOR_NAME": "ci",
        "GIT_AUTHOR_EMAIL": "ci@example.invalid",
    }
    dvc = [sys.executable, "-m", "dvc"]
    _run(["git", "init", "-q"], work, env, 60)
    _run([*dvc, "init", "-q"], work, env, 120)
    # `repro report cell_targets media` runs the chain that the report, the cell targets and the
    # media need (collect ... report, media), not side stages such as the cell calibration
    # figures. Stage times are printed (pytest -s shows them).
    times = timed_repro(["report", "cell_targets", "media"], cwd=work, env=env, echo=False)
    print(f"\ntiny dvc repro: {times['total_s']:.1f} s")
    for s in times["stages"]:
        print(f"  {s['stage']:<24} {s['wall_time_s']} s")

    # Every stage ran and is recorded in the lock file; nothing is left out of date.
    lock = yaml.safe_load((work / "dvc.lock").read_text())["stages"]
    ran = {name.split("@")[0] for name in lock}
    assert set(REQUIRED_STAGES) <= ran, (
        f"stages missing from dvc.lock: {set(REQUIRED_STAGES) - ran}"
    )
    status = _run([*dvc, "status", "--json", "report", "cell_targets", "media"], work, env, 120)
    assert json.loads(status or "{}") == {}, f"pipeline not up to date after repro: {status}"
    params = yaml.safe_load((work / "params.yaml").read_text())
    regimes = params["experiment"]["regimes"]
    assert len(regimes) >= 2, "the tiny experiment runs every stage in two regimes"
    assert {name.split("@")[1].split("-")[0] for name in lock if "@" in name} == set(regimes)
    for regime in regimes:
        _check_regime_outputs(work, regime, params)
        _check_media(work, regime, params)


def _check_regime_outputs(work: Path, regime: str, params: dict) -> None:
    """The outputs of one regime's chain are sane (its own folders, data/<r>, results/<r>)."""
    results = work / "results" / regime
    table = pd.read_csv(results / "table1.csv", keep_default_na=False)
    assert list(table.columns) == TABLE1_COLUMNS
    assert sorted(set(table["mass_kg"].astype(float))) == sorted(params["experiment"]["masses_kg"])
    assert set(table["method"]) == {
        "jgomp",
        "gompfit-unimodal",
        "gompfit-multimodal",
        "uod-toppra",
        "uod-toppra-multimodal",
        "gompst",
    }
    # the practitioner's baseline has a feasible plan in every regime (it needs no learned model)
    uod = table[table["method"].str.startswith("uod-toppra")]
    assert pd.to_numeric(uod["motion_time_s"].replace("", None)).notna().all(), uod
    trials = pd.to_numeric(table["trials"])
    successes = pd.to_numeric(table["successes"])
    assert (successes <= trials).all()
    assert (successes >= 0).all()
    rates = pd.to_numeric(table["success_rate"].replace("", None))
    assert rates.dropna().between(0, 1).all()
    times = pd.to_numeric(table["motion_time_s"].replace("", None)).dropna()
    assert len(times) > 0, "no feasible plan at all in the tiny experiment"
    assert (times > 0.1).all()
    assert (times < 30).all()
    # J-GOMP is at least as fast as any suction-constrained method on the same problems.
    jgomp = pd.to_numeric(table.loc[table["method"] == "jgomp", "motion_time_s"].replace("", None))
    if jgomp.notna().all():
        assert (times >= jgomp.min() - 1e-6).all()

    plans = pd.read_csv(work / "data" / regime / "plans" / "table.csv")
    assert len(plans) > 0
    for path in plans.loc[plans["feasible"], "trajectory"]:
        assert (work / path).is_file(), path
    trial_rows = pd.read_csv(work / "data" / regime / "evaluation" / "trials.csv")
    errors = trial_rows[trial_rows["outcome"] == "error"]
    assert errors.empty, f"executions raised: {errors['reason'].unique().tolist()}"
    plan_errors = plans[plans["status"] == "error"]
    assert plan_errors.empty, f"planner errors: {plan_errors['reason'].unique().tolist()}"
    executed = trial_rows[trial_rows["trial"] >= 0]
    per_case = executed.groupby(["plan_id", "mass_kg"]).size()
    assert (per_case == params["experiment"]["trials"]).all()

    metrics = json.loads((results / "metrics.json").read_text())
    assert metrics["experiment"] == "tiny"
    assert metrics["headline"]["h"] == params["planner"]["h"]
    assert metrics["trials"] == int(trials.sum())
    for name in ("table1.md", "table1.tex", "table1_vs_paper.md"):
        text = (results / name).read_text()
        assert "GOMP-FIT" in text
        assert "J-GOMP" in text
    analytic = json.loads((results / "models" / "analytic.json").read_text())["source"]
    measured = analytic["measured_static_vacuum_kpa"]
    assert analytic["vacuum_source"] == "logs"
    assert analytic["vacuum_kpa_gauge"] == pytest.approx(measured["median_kpa"], abs=1e-3)
    assert 0 < measured["median_kpa"] < analytic["datasheet_vacuum_kpa_gauge"] * 1.5
    targets = json.loads((results / "cell" / "targets.json").read_text())
    assert targets["regime"] == regime
    assert set(targets["targets"]) == {"R1", "R2", "R3"}
    for name in ("suction_grid.png", "success_vs_time.png", "example_boundary.png"):
        data = (results / name).read_bytes()
        assert data[:8] == PNG_MAGIC, name
        assert len(data) < 300_000, name


def _check_media(work: Path, regime: str, params: dict) -> None:
    """One regime's media stage: the video decodes with the frames it reported, the stills are
    small PNGs, each rendered trial is the evaluated one."""
    import imageio.v2 as imageio

    media_results = work / "results" / regime / "media"
    media = json.loads((media_results / "media.json").read_text())
    video = work / "data" / regime / "media" / "example.mp4"
    with imageio.get_reader(video, "ffmpeg") as reader:
        assert reader.count_frames() == media["video"]["frames"]
    assert video.stat().st_size <= params["media"]["max_video_bytes"]
    for name in ("still_jgomp.png", "still_gompst_headline.png"):
        data = (media_results / name).read_bytes()
        assert data[:8] == PNG_MAGIC, name
        assert len(data) < 300_000, name
    example_mass = params["experiment"]["example"]["mass_kg"]
    trial_rows = pd.read_csv(work / "data" / regime / "evaluation" / "trials.csv")
    for run in media["runs"]:
        row = trial_rows[
            (trial_rows["plan_id"] == run["plan_id"])
            & (trial_rows["trial"] == run["trial"])
            & ((trial_rows["mass_kg"] - example_mass).abs() < 1e-9)
        ]
        assert row["outcome"].tolist() == [run["outcome"]], run


def _md5(path: Path) -> str:
    h = hashlib.md5()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def test_committed_results_match_dvc_lock():
    lock_path = REPO_ROOT / "dvc.lock"
    assert lock_path.is_file(), "dvc.lock is not committed (run `dvc repro` and commit it)"
    lock = yaml.safe_load(lock_path.read_text()).get("stages", {})
    checked = 0
    mismatched = []
    for stage, entry in lock.items():
        for out in entry.get("outs", []):
            path = REPO_ROOT / out["path"]
            if not out["path"].startswith("results/") or out.get("md5", "").endswith(".dir"):
                continue
            if not path.is_file():
                mismatched.append(f"{stage}: {out['path']} is missing")
                continue
            if _md5(path) != out["md5"]:
                mismatched.append(f"{stage}: {out['path']} differs from dvc.lock")
            checked += 1
    assert not mismatched, "committed results do not match dvc.lock:\n" + "\n".join(mismatched)
    assert checked > 0, "dvc.lock lists no results/ files"
