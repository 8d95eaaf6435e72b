"""The evaluate stage's work: execute every planned trajectory in the virtual cell.

Each :class:`~gompst.experiments.cases.EvalCase` (a trajectory and a block mass) is executed
``experiment.trials`` times by ``gompst.cell.executor.execute`` with per-trial randomisation drawn
from the case's own seed (:meth:`EvalCase.seed`), so results do not depend on the order of the
cases or on the number of workers. One row per trial goes to the trials table
(:data:`TRIAL_COLUMNS`; ``min_clearance_m``: the executed bodies' smallest distance to the
obstacles, :mod:`gompst.cell.clearance`); a case whose plan is missing (infeasible or failed)
has no trials, and a case whose execution raises is one row with ``outcome = "error"`` and the
reason.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from omegaconf import DictConfig, OmegaConf

from gompst.experiments.batch import BatchJob, Row, backend_from_config, run_chunks
from gompst.experiments.cases import EvalCase, problem_path, variant_record

logger = logging.getLogger(__name__)

TRIAL_COLUMNS = (
    "plan_id",
    "method",
    "h",
    "d_safe",
    "mass_kg",
    "problem",
    "trial",
    "seed",
    "outcome",
    "success",
    "t_fail_s",
    "collided_with",
    "min_clearance_m",
    "motion_time_s",
    "reason",
)
SUCCESS_OUTCOME = "held"


@dataclass(frozen=True)
class EvalTask:
    """One evaluation case with the trajectory file it executes."""

    case: EvalCase
    trajectory: str


@dataclass(frozen=True)
class EvalContext:
    """What an evaluation worker needs (picklable)."""

    params: dict[str, Any]
    trials: int
    base_seed: int


def _outcome_name(outcome: Any) -> str:
    value = getattr(outcome, "value", outcome)
    return str(value).lower()


def evaluate_case(task: EvalTask, cfg: DictConfig, robot: Any, context: EvalContext) -> list[Row]:
    """Execute one trajectory ``context.trials`` times; one row per trial."""
    from gompst.cell.executor import execute
    from gompst.hardware.collection import cell_backend, execute_on_ur
    from gompst.planner.trajectory import Trajectory
    from gompst.problem import load_problem

    executor = execute_on_ur if cell_backend(cfg) == "ur" else execute
    case = task.case
    seed = case.seed(context.base_seed)
    base: Row = {
        "plan_id": case.plan_id,
        **variant_record(case.variant),
        "mass_kg": case.mass_kg,
        "problem": case.problem,
        "seed": seed,
    }
    try:
        traj = Trajectory.load(task.trajectory)
        problem = load_problem(problem_path(cfg, case.problem))
        results = executor(
            traj,
            robot=robot,
            problem=problem,
            params=cfg,
            mass_kg=case.mass_kg,
            trials=context.trials,
            seed=seed,
        )
    except Exception as exc:  # one bad case must not stop the batch: record it
        logger.warning("evaluation of %s at %.3f kg failed: %s", case.plan_id, case.mass_kg, exc)
        return [{**base, "trial": -1, "outcome": "error", "success": False, "reason": repr(exc)}]
    rows = []
    for i, trial in enumerate(results):
        outcome = _outcome_name(trial.outcome)
        collided = getattr(trial, "collided_with", None)
        rows.append(
            {
                **base,
                "trial": i,
                "outcome": outcome,
                "success": outcome == SUCCESS_OUTCOME,
                "t_fail_s": getattr(trial, "t_fail_s", None),
                "collided_with": ",".join(collided)
                if isinstance(collided, list | tuple)
                else collided,
                "min_clearance_m": getattr(trial, "min_clearance_m", None),
                "motion_time_s": getattr(trial, "motion_time_s", traj.motion_time_s),
                "reason": "",
            }
        )
    if len(rows) != context.trials:
        raise RuntimeError(
            f"executor returned {len(rows)} trials for {case.plan_id}, expected {context.trials}"
        )
    return rows


@dataclass(frozen=True)
class EvalWorkerState:
    """An evaluation worker's state, built once per worker: the parameters and the robot."""

    context: EvalContext
    cfg: DictConfig
    robot: Any


def evaluate_setup(context: EvalContext) -> EvalWorkerState:
    """Load the robot once per worker."""
    from gompst.robot.model import load_robot_from_params

    cfg = OmegaConf.create(context.params)
    return EvalWorkerState(context, cfg, load_robot_from_params(cfg))


def evaluate_tasks(state: EvalWorkerState, tasks: list[EvalTask]) -> list[Row]:
    """Execute every task with the worker's state; ``trials`` rows each."""
    rows: list[Row] = []
    for task in tasks:
        rows.extend(evaluate_case(task, state.cfg, state.robot, state.context))
    return rows


EVALUATE_JOB = BatchJob(run=evaluate_tasks, setup=evaluate_setup)


def evaluation_tasks(
    evaluations: tuple[EvalCase, ...] | list[EvalCase], plans: pd.DataFrame
) -> list[EvalTask]:
    """The evaluation cases whose plan is feasible, with their trajectory files.

    ``plans`` is the plans table (``plan_id``, ``feasible``, ``trajectory``). A plan id missing
    from it is an error: the plans table and the cases come from different configurations.
    """
    by_id = plans.set_index("plan_id")
    tasks = []
    for case in evaluations:
        if case.plan_id not in by_id.index:
            raise KeyError(
                f"plan {case.plan_id!r} is not in the plans table: it was written by another "
                "configuration (re-run the plan stage)"
            )
        row = by_id.loc[case.plan_id]
        if bool(row["feasible"]):
            tasks.append(EvalTask(case, str(row["trajectory"])))
    return tasks


def evaluate_all(
    tasks: list[EvalTask], cfg: DictConfig, trials: int, base_seed: int, workers: int
) -> pd.DataFrame:
    """Execute all ``tasks`` on the backend of ``experiment.backend`` (``local``: ``workers``
    processes); the trials table sorted by case and trial. On the arm
    (``experiment.cell_backend: ur``) ``workers`` must be 1 and the backend local. Raises
    :class:`gompst.config.ConfigError` for bad backend settings and
    :class:`gompst.parallel.raycluster.ClusterError` for an unusable Ray cluster (before any
    case)."""
    from gompst.config import ConfigError, get
    from gompst.hardware.collection import cell_backend

    if cell_backend(cfg) == "ur" and (
        workers != 1 or get(cfg, "experiment.backend", str) != "local"
    ):
        raise ConfigError(
            "config key 'experiment.workers' must be 1 and 'experiment.backend' local with "
            "cell_backend: ur (one arm)"
        )
    backend = backend_from_config(cfg, workers)
    context = EvalContext(
        params=OmegaConf.to_container(cfg, resolve=True),  # type: ignore[arg-type]
        trials=trials,
        base_seed=base_seed,
    )
    folders = sorted({str(Path(t.trajectory).parent) for t in tasks})
    rows = run_chunks(
        EVALUATE_JOB,
        context,
        tasks,
        desc="evaluate",
        on_chunk_error=_chunk_errors,
        backend=backend,
        shared_paths=folders,
    )
    return trials_table(rows)


def _chunk_errors(tasks: list[EvalTask], exc: BaseException) -> list[Row]:
    """Error rows for the cases whose worker process died."""
    return [
        {
            "plan_id": t.case.plan_id,
            **variant_record(t.case.variant),
            "mass_kg": t.case.mass_kg,
            "problem": t.case.problem,
            "trial": -1,
            "outcome": "error",
            "success": False,
            "reason": f"worker failed: {type(exc).__name__}: {exc}",
        }
        for t in tasks
    ]


def trials_table(rows: list[Row]) -> pd.DataFrame:
    """Rows → the trials table with :data:`TRIAL_COLUMNS`, sorted by plan, mass and trial."""
    df = pd.DataFrame(rows).reindex(columns=list(TRIAL_COLUMNS))
    df = df.sort_values(["plan_id", "mass_kg", "trial"]).reset_index(drop=True)
    df["success"] = df["success"].fillna(False).astype(bool)
    df["h"] = df["h"].astype("Int64")
    df["reason"] = df["reason"].astype(object).fillna("")
    return df
