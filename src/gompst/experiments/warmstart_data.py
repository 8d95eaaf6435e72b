"""Training data of the learned warm start: GOMP-ST plans of seeded random transport requests.

The distribution (``warmstart.data``, ``conf/warmstart/default.yaml``; docs/warm-start.md):

* **Problems**: the paper's cell (table and wall of ``problem.generate``) with the pick and the
  place tool positions drawn uniformly in two rectangles on either side of the wall (``pick_x_m``
  × ``pick_y_m``, ``place_x_m`` × ``place_y_m``, world frame, top-down grasp at the lift height;
  :func:`gompst.experiments.make_problems.transport_problem`), the direction reversed with
  probability ``reverse_fraction``. A draw the generator rejects (out of reach, limits, clearance)
  is redrawn. The paper's three problems lie inside these rectangles; ``paper_requests`` more
  requests use them as they are, so they are a subset of the distribution, not all of it.
* **Requests**: GOMP-ST with the regime's selected model of a history drawn from ``h_values``,
  ``d_safe ~ U(d_safe)``, mass ``~ U(mass_kg)``.

Every draw comes from one ``numpy`` generator seeded with ``seed``, in a fixed order, so the set
depends on the settings alone. The first ``held_back`` random problems are held back from
training (the warm start's test set, never seen by the network); the paper requests are always
training data. Each request is planned *cold* (no warm start) with the pipeline's planner
settings on the batch backend; infeasible plans are kept as rows (the network learns only from
feasible ones).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from gompst.config import get, settings
from gompst.parallel import BatchJob, Row, backend_from_config, run_chunks

logger = logging.getLogger(__name__)

__all__ = [
    "DATA_COLUMNS",
    "WarmStartDataSettings",
    "WarmStartRequest",
    "draw_requests",
    "plan_requests",
    "write_dataset",
]

#: Scalar columns of the dataset's table (one row per request; arrays go to the ``.npz``).
DATA_COLUMNS = (
    "index",
    "split",
    "origin",
    "h",
    "d_safe",
    "mass_kg",
    "status",
    "feasible",
    "horizon",
    "motion_time_s",
    "compute_time_s",
    "qp_solves",
    "reason",
)


@dataclass(frozen=True)
class WarmStartDataSettings:
    """The ``warmstart.data`` group (see the module docstring). Ranges are ``[low, high]``
    (m, kg, 1); ``problems`` random problems of which the first ``held_back`` are the test set;
    ``paper_requests`` requests on the paper's problems (training). Raises ``ValueError`` for an
    empty or inverted range, a fraction outside [0, 1] or more held-back problems than drawn."""

    problems: int
    held_back: int
    paper_requests: int
    seed: int
    pick_x_m: tuple[float, ...]
    pick_y_m: tuple[float, ...]
    place_x_m: tuple[float, ...]
    place_y_m: tuple[float, ...]
    reverse_fraction: float
    mass_kg: tuple[float, ...]
    d_safe: tuple[float, ...]
    h_values: tuple[int, ...]
    max_redraws: int

    def __post_init__(self) -> None:
        for name in ("pick_x_m", "pick_y_m", "place_x_m", "place_y_m", "mass_kg", "d_safe"):
            low_high = getattr(self, name)
            if len(low_high) != 2 or not low_high[0] <= low_high[1]:
                raise ValueError(f"'{name}' must be [low, high] with low <= high, got {low_high}")
        if not self.d_safe[0] > 0.0 and self.d_safe[1] < 1.0:
            raise ValueError(f"'d_safe' must lie inside (0, 1), got {self.d_safe}")
        if not self.mass_kg[0] > 0.0:
            raise ValueError(f"'mass_kg' must be > 0 kg, got {self.mass_kg}")
        if not 0.0 <= self.reverse_fraction <= 1.0:
            raise ValueError(f"'reverse_fraction' must be in [0, 1], got {self.reverse_fraction}")
        if self.problems < 1 or not 0 <= self.held_back < self.problems:
            raise ValueError(
                f"need problems >= 1 and 0 <= held_back < problems, got {self.problems}, "
                f"{self.held_back}"
            )
        if self.paper_requests < 0 or self.max_redraws < 1:
            raise ValueError("'paper_requests' must be >= 0 and 'max_redraws' >= 1")
        if not self.h_values or any(h < 1 for h in self.h_values):
            raise ValueError(f"'h_values' must be histories >= 1, got {self.h_values}")


@dataclass(frozen=True)
class WarmStartRequest:
    """One GOMP-ST request of the dataset: ``problem`` (the mapping of a
    :class:`gompst.problem.Problem` with a joint goal, ``Problem.to_dict``: picklable for the
    workers), the model's history ``h``, ``d_safe``, ``mass_kg``; ``split`` is ``train`` or
    ``held_back``; ``origin`` ``random`` or the paper problem's name."""

    index: int
    split: str
    origin: str
    problem: dict[str, Any]
    h: int
    d_safe: float
    mass_kg: float


def _uniform(rng: np.random.Generator, low_high: Sequence[float]) -> float:
    return float(rng.uniform(low_high[0], low_high[1]))


def draw_requests(
    cfg: DictConfig, robot: Any, data: WarmStartDataSettings, paper_problems: Sequence[Any]
) -> list[WarmStartRequest]:
    """The dataset's requests in their fixed order: ``data.problems`` random problems (the first
    ``data.held_back`` of them held back), then ``data.paper_requests`` on ``paper_problems``
    (cycled). Raises ``RuntimeError`` if ``data.max_redraws`` consecutive draws are rejected by the
    problem generator (the rectangles lie outside the reachable, collision-free workspace)."""
    from gompst.experiments.make_problems import InfeasibleProblem, transport_problem

    gen = OmegaConf.create(get(cfg, "problem.generate", dict))
    rng = np.random.default_rng(data.seed)
    requests: list[WarmStartRequest] = []

    def request_params() -> tuple[int, float, float]:
        h = int(data.h_values[int(rng.integers(len(data.h_values)))])
        return h, _uniform(rng, data.d_safe), _uniform(rng, data.mass_kg)

    for i in range(data.problems):
        for _attempt in range(data.max_redraws):
            pick = (_uniform(rng, data.pick_x_m), _uniform(rng, data.pick_y_m))
            place = (_uniform(rng, data.place_x_m), _uniform(rng, data.place_y_m))
            if rng.uniform() < data.reverse_fraction:
                pick, place = place, pick
            name = f"random_{i:04d}"
            notes = f"warm-start training draw {i} (seed {data.seed})"
            try:
                problem = transport_problem(robot, gen, cfg.object, pick, place, name, notes)
                break
            except InfeasibleProblem as exc:
                logger.debug("draw %d rejected: %s", i, exc)
        else:
            raise RuntimeError(
                f"warmstart.data: {data.max_redraws} consecutive draws rejected by the problem "
                "generator; the pick/place rectangles lie outside the reachable workspace"
            )
        h, d_safe, mass = request_params()
        split = "held_back" if i < data.held_back else "train"
        requests.append(WarmStartRequest(i, split, "random", problem.to_dict(), h, d_safe, mass))
    for k in range(data.paper_requests):
        problem = paper_problems[k % len(paper_problems)]
        h, d_safe, mass = request_params()
        requests.append(
            WarmStartRequest(
                len(requests), "train", problem.name, problem.to_dict(), h, d_safe, mass
            )
        )
    return requests


@dataclass(frozen=True)
class DataContext:
    """What a data worker needs (picklable): the parameters as a plain dict."""

    params: dict[str, Any]


@dataclass(frozen=True)
class DataWorkerState:
    cfg: DictConfig
    robot: Any
    planner: Any
    cache: Any


def _setup(context: DataContext) -> DataWorkerState:
    from gompst.planner import PlannerSettings, QPCache
    from gompst.robot.model import load_robot_from_params

    cfg = OmegaConf.create(context.params)
    return DataWorkerState(
        cfg, load_robot_from_params(cfg), settings(cfg, "planner", PlannerSettings), QPCache()
    )


def _plan_one(state: DataWorkerState, req: WarmStartRequest) -> Row:
    from gompst.experiments.cases import Variant, model_path
    from gompst.planner import PlanRequest, plan
    from gompst.problem import problem_from_dict

    row: Row = {
        "index": req.index,
        "split": req.split,
        "origin": req.origin,
        "h": req.h,
        "d_safe": req.d_safe,
        "mass_kg": req.mass_kg,
        "start_q": np.asarray(req.problem["start_q"], dtype=float),
        "goal_q": np.asarray(req.problem["goal"]["q"], dtype=float),
        "q": None,
    }
    try:
        request = PlanRequest(
            problem=problem_from_dict(req.problem, f"request {req.index}"),
            planner="gompst",
            mass_kg=req.mass_kg,
            model_path=model_path(state.cfg, Variant("gompst", req.h, round(req.d_safe, 6))),
            d_safe=req.d_safe,
            t_step_s=state.planner.t_step_s,
        )
        result = plan(request, state.robot, state.planner, cache=state.cache)
    except Exception as exc:  # one bad request must not end the batch: record it
        logger.warning("warm-start request %d failed: %s", req.index, exc)
        row.update(status="error", feasible=False, reason=f"{type(exc).__name__}: {exc}")
        return row
    row.update(
        status=result.status.value,
        feasible=result.feasible,
        horizon=result.horizon if result.feasible else None,
        motion_time_s=result.motion_time_s,
        compute_time_s=result.compute_time_s,
        qp_solves=result.qp_solves,
        reason=result.reason,
    )
    if result.feasible:
        row["q"] = np.asarray(result.trajectory.q, dtype=float)
    return row


def _plan_chunk(state: DataWorkerState, requests: list[WarmStartRequest]) -> list[Row]:
    return [_plan_one(state, req) for req in requests]


DATA_JOB = BatchJob(run=_plan_chunk, setup=_setup)


def plan_requests(requests: Sequence[WarmStartRequest], cfg: DictConfig, workers: int) -> list[Row]:
    """Plan every request cold on the configured backend; rows in request order (each with
    ``start_q``, ``goal_q`` (6,) and, when feasible, ``q`` (H+1, 6) rad)."""
    backend = backend_from_config(cfg, workers)
    context = DataContext(OmegaConf.to_container(cfg, resolve=True))  # type: ignore[arg-type]
    rows = run_chunks(
        DATA_JOB,
        context,
        list(requests),
        desc="warm-start plans",
        backend=backend,
        shared_paths=[get(cfg, "paths.models", str)],
    )
    return sorted(rows, key=lambda r: r["index"])


def write_dataset(rows: Sequence[Row], npz_path: Path, csv_path: Path) -> None:
    """``npz_path``: ``start_q``, ``goal_q`` (N, 6), ``h``, ``d_safe``, ``mass_kg``,
    ``horizon`` (N,; −1 when infeasible), ``held_back`` (N,) bool, and the trajectories
    ``q`` (N, H_max + 1, 6) padded with each one's goal (rad); ``csv_path``: the scalar
    columns :data:`DATA_COLUMNS`. Both written atomically."""
    from gompst.io import atomic_path, atomic_write_text

    n = len(rows)
    horizons = np.array([r.get("horizon") or -1 for r in rows], dtype=np.int64)
    h_cap = max(1, int(horizons.max(initial=0)))
    q = np.zeros((n, h_cap + 1, 6))
    for k, row in enumerate(rows):
        q[k] = row["goal_q"]
        if row["q"] is not None:
            q[k, : row["q"].shape[0]] = row["q"]
    arrays = {
        "start_q": np.stack([r["start_q"] for r in rows]),
        "goal_q": np.stack([r["goal_q"] for r in rows]),
        "h": np.array([r["h"] for r in rows], dtype=np.int64),
        "d_safe": np.array([r["d_safe"] for r in rows]),
        "mass_kg": np.array([r["mass_kg"] for r in rows]),
        "horizon": horizons,
        "held_back": np.array([r["split"] == "held_back" for r in rows]),
        "q": q,
    }
    with atomic_path(npz_path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    table = pd.DataFrame([{c: r.get(c) for c in DATA_COLUMNS} for r in rows])
    atomic_write_text(csv_path, table.to_csv(index=False, float_format="%.6g"))
