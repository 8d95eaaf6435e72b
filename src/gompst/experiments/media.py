"""The media stage's work: the example problem as a video and as multi-exposure stills.

For ``experiment.example`` (problem and block mass) the J-GOMP, multimodal GOMP-FIT and
headline GOMP-ST ``(planner.h, planner.d_safe)`` trajectories are executed in the cell exactly
as the evaluate stage executed them (the case's seed, trial ``media.trial``) with a recorder,
and drawn side by side on one clock (:func:`gompst.cell.video.render_video`), each with the
headline learned model's g_θ along it. The rendered trial's outcome and separation time are
checked against the evaluate stage's trials table: rendering must not change the physics.
Stills: J-GOMP and headline GOMP-ST, one fixed camera for both.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from gompst.config import ConfigError, get, get_float, get_int
from gompst.experiments.cases import EvalCase, PlanCase, Variant, headline_variant, model_path

logger = logging.getLogger(__name__)

MEDIA_KEYS = (
    "width",
    "height",
    "panel_height",
    "fps",
    "slow_motion",
    "exaggeration",
    "lead_s",
    "closeup",
    "crf",
)
VIDEO_NAME = "example.mp4"
STILL_NAMES = {"jgomp": "still_jgomp.png", "gompst": "still_gompst_headline.png"}


@dataclass(frozen=True)
class ExampleRun:
    """One panel: a variant's trajectory for the example and the case it was evaluated as."""

    variant: Variant
    case: EvalCase
    trajectory: Path


def media_settings(cfg: DictConfig) -> Any:
    """The video settings of the ``media`` group (:class:`gompst.cell.video.VideoSettings`)."""
    from gompst.cell.video import MediaInputError, VideoSettings

    media = get(cfg, "media", dict)
    missing = [k for k in MEDIA_KEYS if k not in media]
    if missing:  # every value is in conf/media: no code default stands in for one
        raise ConfigError(f"config key 'media.{missing[0]}' is missing")
    try:
        return VideoSettings.from_config({k: media[k] for k in MEDIA_KEYS})
    except (MediaInputError, TypeError) as exc:
        raise ConfigError(f"config group 'media': {exc}") from None


def example_runs(cfg: DictConfig, plans: pd.DataFrame) -> tuple[list[ExampleRun], list[str]]:
    """The example's J-GOMP, multimodal GOMP-FIT and headline GOMP-ST runs with a feasible plan,
    and the labels of those without one."""
    problem = get(cfg, "experiment.example.problem", str)
    mass = get_float(cfg, "experiment.example.mass_kg", minimum=0.0)
    runs, missing = [], []
    for variant in (Variant("jgomp"), Variant("gompfit-multimodal"), headline_variant(cfg)):
        plan = PlanCase(variant, problem, mass if variant.uses_mass else None, "table")
        rows = plans[plans["plan_id"] == plan.plan_id]
        if rows.empty or not bool(rows.iloc[0]["feasible"]):
            missing.append(variant.label)
            continue
        case = EvalCase(variant, problem, mass, plan.plan_id)
        runs.append(ExampleRun(variant, case, Path(str(rows.iloc[0]["trajectory"]))))
    return runs, missing


def check_against_trials(run: ExampleRun, trial: int, result: Any, trials: pd.DataFrame) -> None:
    """Raise if the rendered trial's outcome or ``t_fail_s`` differs from the trials table."""
    rows = trials[
        (trials["plan_id"] == run.case.plan_id)
        & np.isclose(trials["mass_kg"], run.case.mass_kg)
        & (trials["trial"] == trial)
    ]
    if rows.empty:
        logger.warning("%s trial %d is not in the trials table: not compared", run.case, trial)
        return
    row = rows.iloc[0]
    expected_fail = None if pd.isna(row["t_fail_s"]) else float(row["t_fail_s"])
    same_fail = (expected_fail is None and result.t_fail_s is None) or (
        expected_fail is not None
        and result.t_fail_s is not None
        and math.isclose(expected_fail, result.t_fail_s, abs_tol=1e-9)
    )
    if row["outcome"] != result.outcome.value or not same_fail:
        raise RuntimeError(
            f"{run.case.plan_id} trial {trial}: rendered {result.outcome.value} "
            f"(t_fail {result.t_fail_s}) but the evaluation recorded {row['outcome']} "
            f"(t_fail {expected_fail}); rendering must not change the run"
        )


def no_plan_card(path: Path, text: str, settings: Any) -> None:
    """A still that says why there is no motion to show (a plan that is infeasible)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from gompst.io import atomic_path

    fig = Figure(figsize=(settings.width / 100, settings.height / 100), dpi=100)
    FigureCanvasAgg(fig)
    fig.text(0.5, 0.5, text, ha="center", va="center", wrap=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")


def render_media(
    cfg: DictConfig,
    plans: pd.DataFrame,
    trials: pd.DataFrame,
    video_path: Path,
    stills_dir: Path,
    progress: bool = True,
) -> dict[str, Any]:
    """Render the example's video and stills; returns the summary written to ``media.json``."""
    from gompst.cell.executor import Executor
    from gompst.cell.params import CellParams
    from gompst.cell.video import Trace, record_trial, render_still, render_video
    from gompst.cell.video import shared_camera as camera_for
    from gompst.constraints.learned import g_along_trajectory
    from gompst.experiments.cases import problem_path
    from gompst.planner.trajectory import Trajectory
    from gompst.problem import load_problem
    from gompst.robot.model import load_robot_from_params

    settings = media_settings(cfg)
    trial = get_int(cfg, "media.trial", minimum=0)
    exposures = get_int(cfg, "media.exposures", minimum=2)
    still_scale = get_int(cfg, "media.still_scale", minimum=1)
    max_bytes = get_int(cfg, "media.max_video_bytes", minimum=1)
    base_seed = get_int(cfg, "experiment.seed")
    headline = headline_variant(cfg)
    runs, missing = example_runs(cfg, plans)
    robot = load_robot_from_params(cfg)
    problem_name = get(cfg, "experiment.example.problem", str)
    problem = load_problem(problem_path(cfg, problem_name))
    cell = CellParams.from_config(cfg.cell)
    executor = Executor(
        robot,
        cell,
        problem.obstacles,
        problem.footprint_m,
        problem.density_kg_m3,
        hold_s=cell.execute_hold_s,
    )
    mass = get_float(cfg, "experiment.example.mass_kg", minimum=0.0)
    model = model_path(cfg, headline)
    footages, summary_runs = {}, []
    for run in runs:
        traj = Trajectory.load(run.trajectory)
        g = Trace(traj.times_s, g_along_trajectory(robot, model, mass, traj, headline.d_safe))
        result, footage = record_trial(
            executor,
            traj,
            mass,
            trial,
            run.case.seed(base_seed),
            settings,
            run.variant.label,
            g,
            headline.d_safe,
        )
        check_against_trials(run, trial, result, trials)
        footages[run.variant.method] = footage
        summary_runs.append(
            {
                "variant": run.variant.label,
                "plan_id": run.case.plan_id,
                "trial": trial,
                "outcome": result.outcome.value,
                "t_fail_s": result.t_fail_s,
                "motion_time_s": round(traj.motion_time_s, 4),
            }
        )
    if not footages:
        raise RuntimeError(
            f"no feasible plan for the example {problem_name} @ {mass:g} kg: nothing to render"
        )
    camera = camera_for(list(footages.values()), settings)
    info = render_video(list(footages.values()), video_path, settings, camera, progress)
    if info.bytes > max_bytes:
        raise RuntimeError(
            f"{video_path}: {info.bytes} bytes exceeds media.max_video_bytes = {max_bytes} "
            "(raise media.crf or lower the size)"
        )
    stills = {}
    for method, name in STILL_NAMES.items():
        path = stills_dir / name
        label = headline.label if method == "gompst" else Variant(method).label
        if method in footages:
            render_still(footages[method], path, settings, exposures, camera, still_scale)
        else:
            no_plan_card(
                path, f"No feasible {label} plan for {problem_name} @ {mass:g} kg", settings
            )
        stills[label] = str(path)
    return {
        "problem": problem_name,
        "mass_kg": mass,
        "runs": summary_runs,
        "without_plan": missing,
        "video": {k: v for k, v in info.to_dict().items() if k != "path"},
        "exaggeration": settings.exaggeration,
        "exposures": exposures,
        "stills": stills,
    }
