"""``gompst plan``: plan one problem file with one preset and write the trajectory (.npz).

Last stdout line (JSON): ``feasible``, ``motion_time_s``, ``compute_time_s``, ``horizon``,
``t_step``, ``qp_solves`` (+ ``status``, ``reason``, ``worst_violation``, ``iterations``,
``planner``, ``out``). Exit 0 when feasible, 2 on bad input (malformed problem file, goal out of
reach, start outside the joint limits, model file missing or for another ``t_step`` …), 3 when
infeasible (e.g. goal in collision, no feasible horizon). An option that does not apply to the
preset is an error (``--d-safe`` is GOMP-ST's alone; ``jgomp`` takes no ``--model``), and ``--out``
is checked before the plan is computed.
"""

from __future__ import annotations

import argparse
import logging

from gompst.cli import (
    EXIT_INFEASIBLE,
    EXIT_OK,
    BadInput,
    CommandResult,
    check_output_file,
    load_params_or_bad_input,
    load_problem_or_bad_input,
    number_option,
    path_option,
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
    p.add_argument("--problem", required=True, type=path_option, help="problem file (YAML)")
    p.add_argument("--planner", required=True, choices=PRESETS, help="planner preset")
    p.add_argument(
        "--model",
        type=path_option,
        default=None,
        help=(
            "constraint model file (gompst: the learned .pt; gompfit-*, uod-toppra-multimodal: "
            "the analytic .json)"
        ),
    )
    p.add_argument(
        "--mass", type=number_option("mass"), default=None, help="held mass (kg), 0.05..5"
    )
    p.add_argument(
        "--d-safe",
        type=number_option("d_safe"),
        default=None,
        help="GOMP-ST threshold in [0, 1) (gompst only)",
    )
    p.add_argument(
        "--t-step",
        type=number_option("t_step"),
        default=None,
        help="waypoint spacing (s), a multiple of the control period, at most 1",
    )
    p.add_argument(
        "--params", type=path_option, default=None, help="params.yaml (default: the repo's)"
    )
    p.add_argument("--out", required=True, type=path_option, help="trajectory file to write (.npz)")
    p.set_defaults(handler=run_plan)


#: Config groups ``gompst plan`` reads (checked against the repository's params first).
PLAN_PARAM_GROUPS = ("robot", "gripper", "object", "planner")


def check_preset_options(args: argparse.Namespace) -> None:
    """Raise :class:`BadInput` for an option the chosen preset does not use (it would be ignored
    silently otherwise) or a required one it lacks."""
    if args.d_safe is not None and args.planner != "gompst":
        raise BadInput(f"--d-safe applies to the gompst preset only, not {args.planner}")
    if args.model is not None and args.planner in ("jgomp", "uod-toppra"):
        raise BadInput(f"--model does not apply to {args.planner} (it has no suction constraint)")
    if args.model is None and args.planner == "gompst":
        raise BadInput("--model is required for gompst (the learned model file, .pt)")


def run_plan(args: argparse.Namespace) -> CommandResult:
    from gompst.config import ConfigError, settings
    from gompst.planner import PlanInputError, PlannerSettings, PlanRequest, plan
    from gompst.robot.model import ObjectSettings, RobotSettings, load_robot_from_params

    check_preset_options(args)
    check_output_file(args.out, "--out")
    params = load_params_or_bad_input(args.params, PLAN_PARAM_GROUPS)
    problem = load_problem_or_bad_input(args.problem)
    mass = args.mass
    try:
        planner = settings(params, "planner", PlannerSettings)
        if mass is None:  # J-GOMP too: the held block's collision geometry
            mass = settings(params, "object", ObjectSettings).default_mass_kg
        period = settings(params, "robot", RobotSettings).control_period_s
    except ConfigError as exc:
        raise BadInput(str(exc)) from None
    t_step = args.t_step if args.t_step is not None else planner.t_step_s
    ratio = t_step / period
    # before the robot is loaded: a wrong --t-step is a usage error, not a planner failure
    if args.t_step is not None and (round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6):
        raise BadInput(
            f"--t-step {t_step} s is not a whole multiple of the control period {period} s"
        )
    try:
        robot = load_robot_from_params(params)
    except ConfigError as exc:
        raise BadInput(str(exc)) from None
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
    try:
        result.trajectory.save(args.out)
    except OSError as exc:  # checked before planning; the folder can still vanish meanwhile
        raise BadInput(f"--out {args.out}: cannot write ({exc.strerror or exc})") from None
    payload["out"] = str(args.out)
    return CommandResult(payload, EXIT_OK)
