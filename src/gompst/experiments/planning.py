"""The plan stage's work: compute every plan case's trajectory and tabulate the outcomes.

Each :class:`~gompst.experiments.cases.PlanCase` is planned with
``gompst.planner.plan(PlanRequest, robot, PlannerSettings)``; its trajectory is written to
``{paths.plans}/{kind}/{plan_id}.npz`` and one row per case goes to the plans table (columns
:data:`PLAN_COLUMNS`). An infeasible plan or a planner error is a row with its status and reason,
never the end of the batch.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from omegaconf import DictConfig, OmegaConf

from gompst.config import settings
from gompst.experiments.batch import BatchJob, Row, backend_from_config, run_chunks
from gompst.experiments.cases import PlanCase, model_path, problem_path, variant_record

logger = logging.getLogger(__name__)

PLAN_COLUMNS = (
    "plan_id",
    "kind",
    "method",
    "h",
    "d_safe",
    "mass_kg",
    "planning_mass_kg",
    "problem",
    "status",
    "feasible",
    "motion_time_s",
    "compute_time_s",
    "horizon",
    "iterations",
    "qp_solves",
    "worst_violation",
    "reason",
    "trajectory",
)


@dataclass(frozen=True)
class PlanContext:
    """What a plan worker needs (picklable): the parameters as a plain dict, the folder the
    trajectories are written to (``write_dir``) and the one the table records (``final_dir``,
    where the stage moves them once the batch is complete), and the mass used for the held
    block's geometry by mass-independent presets."""

    params: dict[str, Any]
    write_dir: str
    final_dir: str
    geometry_mass_kg: float


def _status_name(status: Any) -> str:
    value = getattr(status, "value", status)
    return str(getattr(status, "name", value) if not isinstance(value, str) else value).lower()


def plan_case(
    case: PlanCase,
    cfg: DictConfig,
    robot: Any,
    context: PlanContext,
    settings: Any,
    cache: Any = None,
) -> Row:
    """Plan one case and write its trajectory; returns its row of the plans table.

    ``settings``: the planner's (``gompst.planner.PlannerSettings``); ``cache``: its
    compiled-QP cache (``gompst.planner.QPCache``), shared by the cases of one worker so each QP
    structure is compiled once.
    """
    from gompst.planner import PlanRequest, plan
    from gompst.problem import load_problem

    row: Row = {
        "plan_id": case.plan_id,
        "kind": case.kind,
        **variant_record(case.variant),
        "mass_kg": case.mass_kg,
        "planning_mass_kg": case.mass_kg if case.mass_kg is not None else context.geometry_mass_kg,
        "problem": case.problem,
    }
    start = time.perf_counter()
    try:
        problem = load_problem(problem_path(cfg, case.problem))
        request = PlanRequest(
            problem=problem,
            planner=case.variant.method,
            mass_kg=row["planning_mass_kg"],
            model_path=model_path(cfg, case.variant),
            d_safe=case.variant.d_safe,
            t_step_s=settings.t_step_s,
        )
        result = plan(request, robot, settings, cache=cache)
    except Exception as exc:  # one bad case must not stop the batch: record it
        logger.warning("plan %s failed: %s", case.plan_id, exc)
        row.update(
            status="error",
            feasible=False,
            compute_time_s=time.perf_counter() - start,
            reason=f"{type(exc).__name__}: {exc}",
        )
        return row
    status = _status_name(result.status)
    feasible = bool(result.feasible) and result.trajectory is not None
    row.update(
        status=status,
        feasible=feasible,
        motion_time_s=result.motion_time_s if feasible else None,
        compute_time_s=result.compute_time_s,
        horizon=result.horizon,
        iterations=result.iterations,
        qp_solves=result.qp_solves,
        worst_violation=result.worst_violation,
        reason=result.reason or "",
    )
    if feasible:
        name = f"{case.plan_id}.npz"
        traj = result.trajectory
        meta = {**traj.metadata, "plan_id": case.plan_id, "kind": case.kind}
        meta.update(variant_record(case.variant), problem=case.problem, mass_kg=case.mass_kg)
        dataclasses.replace(traj, metadata=meta).save(Path(context.write_dir) / name)
        row["trajectory"] = str(Path(context.final_dir) / name)
    return row


@dataclass(frozen=True)
class PlanWorkerState:
    """A plan worker's state, built once per worker: the parameters, the robot, the planner
    settings and the compiled-QP cache its cases share."""

    context: PlanContext
    cfg: DictConfig
    robot: Any
    planner: Any
    cache: Any


def plan_setup(context: PlanContext) -> PlanWorkerState:
    """Load the robot and the planner settings, start an empty QP cache."""
    from gompst.planner import PlannerSettings, QPCache
    from gompst.robot.model import load_robot_from_params

    cfg = OmegaConf.create(context.params)
    robot = load_robot_from_params(cfg)
    planner = settings(cfg, "planner", PlannerSettings)
    return PlanWorkerState(context, cfg, robot, planner, QPCache())


def plan_cases(state: PlanWorkerState, cases: list[PlanCase]) -> list[Row]:
    """Plan every case with the worker's state; one row each."""
    return [
        plan_case(case, state.cfg, state.robot, state.context, state.planner, state.cache)
        for case in cases
    ]


PLAN_JOB = BatchJob(run=plan_cases, setup=plan_setup)


def plan_all(
    cases: tuple[PlanCase, ...] | list[PlanCase],
    cfg: DictConfig,
    write_dir: Path | str,
    final_dir: Path | str,
    geometry_mass_kg: float,
    workers: int,
) -> pd.DataFrame:
    """Plan all ``cases`` on the backend of ``experiment.backend`` (``local``: ``workers``
    processes); the plans table in case order.

    Trajectories are written to ``write_dir``; the table's ``trajectory`` column names them in
    ``final_dir`` (the caller moves ``write_dir`` there, e.g. with ``atomic_directory``).
    Raises :class:`gompst.config.ConfigError` for bad planner or backend settings and
    :class:`gompst.parallel.raycluster.ClusterError` for an unusable Ray cluster (before any plan).
    """
    from gompst.planner import PlannerSettings

    settings(cfg, "planner", PlannerSettings)
    backend = backend_from_config(cfg, workers)
    context = PlanContext(
        params=OmegaConf.to_container(cfg, resolve=True),  # type: ignore[arg-type]
        write_dir=str(write_dir),
        final_dir=str(final_dir),
        geometry_mass_kg=geometry_mass_kg,
    )
    rows = run_chunks(
        PLAN_JOB,
        context,
        list(cases),
        desc="plan",
        on_chunk_error=_chunk_error_rows,
        backend=backend,
        shared_paths=[str(write_dir)],
    )
    return plans_table(rows, [c.plan_id for c in cases])


def _chunk_error_rows(cases: list[PlanCase], exc: BaseException) -> list[Row]:
    """Rows for the cases whose worker process died."""
    return [
        {
            "plan_id": c.plan_id,
            "kind": c.kind,
            **variant_record(c.variant),
            "mass_kg": c.mass_kg,
            "problem": c.problem,
            "status": "error",
            "feasible": False,
            "reason": f"worker failed: {type(exc).__name__}: {exc}",
        }
        for c in cases
    ]


def plans_table(rows: list[Row], order: list[str]) -> pd.DataFrame:
    """Rows → the plans table with :data:`PLAN_COLUMNS`, sorted as ``order`` (plan ids)."""
    df = pd.DataFrame(rows).reindex(columns=list(PLAN_COLUMNS))
    rank = {pid: i for i, pid in enumerate(order)}
    df = df.sort_values("plan_id", key=lambda s: s.map(rank)).reset_index(drop=True)
    df["feasible"] = df["feasible"].fillna(False).astype(bool)
    for col in ("h", "horizon", "iterations", "qp_solves"):
        df[col] = pd.to_numeric(df[col]).astype("Int64")
    df["reason"] = df["reason"].astype(object).fillna("")
    return df
