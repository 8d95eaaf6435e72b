"""``gompst plan``: plan one problem file with one preset and write the trajectory (.npz).

Last stdout line (JSON): ``feasible``, ``motion_time_s``, ``compute_time_s``, ``horizon``,
``t_step``, ``qp_solves`` (+ ``status``, ``reason``, ``worst_violation``, ``iterations``,
``planner``, ``out``). Exit 0 when feasible, 2 on bad input (malformed problem file, goal out of
reach, start outside the joint limits, model file missing or for another ``t_step`` …), 3 when
infeasible (e.g. goal in collision, no feasible horizon).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from gompst.cli import (
    EXIT_INFEASIBLE,
    EXIT_OK,
    BadInput,
    CommandResult,
    load_params_or_bad_input,
    load_problem_or_bad_input,
)

log = logging.getLogger(__name__)

__all__ = ["register", "run_plan"]


def register(subparsers: argparse._SubParsersAction) -> None:
    from gompst.planner.presets import PRESETS

    p = subparsers.add_parser(
        "plan",
        help="time-optimal motion plan for a problem file",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("--problem", required=True, type=Path, help="problem file (YAML)")
    p.add_argument("--planner", required=True, choices=PRESETS, help="planner preset")
    p.add_argument("--model", type=Path, default=None, help="constraint model file")
    p.add_argument("--mass", type=float, default=None, help="held mass (kg)")
    p.add_argument("--d-safe", type=float, default=None, help="GOMP-ST threshold in [0, 1)")
    p.add_argument("--t-step", type=float, default=None, help="waypoint spacing (s)")
    p.add_argument("--params", type=Path, default=None, help="params.yaml (default: the repo's)")
    p.add_argument("--out", required=True, type=Path, help="trajectory file to write (.npz)")
    p.set_defaults(handler=run_plan)


def run_plan(args: argparse.Namespace) -> CommandResult:
    from gompst.config import ConfigError, settings
    from gompst.planner import PlanInputError, PlannerSettings, PlanRequest, plan
    from gompst.robot.model import ObjectSettings, load_robot_from_params

    params = load_params_or_bad_input(args.params)
    problem = load_problem_or_bad_input(args.problem)
    mass = args.mass
    if mass is not None and not mass > 0:
        raise BadInput(f"--mass must be > 0 kg, got {mass}")
    try:
        planner = settings(params, "planner", PlannerSettings)
        if mass is None:  # J-GOMP too: the held block's collision geometry
            mass = settings(params, "object", ObjectSettings).default_mass_kg
        robot = load_robot_from_params(params)
    except ConfigError as exc:
        raise BadInput(str(exc)) from None
    t_step = args.t_step if args.t_step is not None else planner.t_step_s
    request = PlanRequest(
        problem=problem,
        planner=args.planner,
        mass_kg=mass,
        model_path=args.model,
        d_safe=args.d_safe,  # None: planner.d_safe (GOMP-ST)
        t_step_s=t_step,
    )
    try:
        result = plan(request, robot, planner)
    except PlanInputError as exc:
        raise BadInput(str(exc)) from None
    payload = {
        "feasible": result.feasible,
        "status": result.status.value,
        "motion_time_s": result.motion_time_s,
        "compute_time_s": result.compute_time_s,
        "horizon": result.horizon if result.feasible else None,
        "t_step": t_step,
        "qp_solves": result.qp_solves,
        "iterations": result.iterations,
        "worst_violation": result.worst_violation,
        "reason": result.reason,
        "planner": args.planner,
        "out": None,
    }
    if not result.feasible:
        return CommandResult(payload, EXIT_INFEASIBLE)
    result.trajectory.save(args.out)
    payload["out"] = str(args.out)
    return CommandResult(payload, EXIT_OK)
