"""``gompst lift --backend ur`` and ``gompst execute --backend ur``: the runs on a UR arm.

Same options and payloads as the virtual cell's commands (:mod:`gompst.cell.commands`), plus
``--robot-ip IP`` (default ``hardware.robot_ip``; ``simulated``: the simulated UR over the
virtual cell), ``--dry-run`` (every check, the payload gains ``plan``: what would be sent;
nothing moves, no vacuum) and ``--move-to-start``. Exit 2 when a run is refused before motion
(limits, start pose, speed slider, safety mode, no robot IP) and 4 when it was aborted during
motion (protective or emergency stop, lost connection, speed slider, pressure sensor): the
payload then names ``aborted`` and the aborted log.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from gompst.cli import (
    EXIT_OK,
    BadInput,
    CommandResult,
    check_output_dir,
    load_params_or_bad_input,
    load_problem_or_bad_input,
    path_option,
)

EXIT_ABORTED = 4
HARDWARE_PARAM_GROUPS = ("robot", "gripper", "object", "cell", "hardware", "label")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``--backend virtual|ur``, ``--robot-ip``, ``--dry-run``, ``--move-to-start`` (and
    ``execute --log-dir``) to the cell's ``lift`` and ``execute`` (registered before this), and
    route ``--backend ur`` here."""
    for name, run_ur in (("lift", run_lift_ur), ("execute", run_execute_ur)):
        parser = subparsers.choices[name]
        parser.add_argument(
            "--backend",
            choices=("virtual", "ur"),
            default="virtual",
            help="virtual: the MuJoCo cell; ur: a UR arm through ur_rtde (docs/hardware.md)",
        )
        parser.add_argument(
            "--robot-ip",
            default=None,
            help="--backend ur: the controller's IP (default hardware.robot_ip); 'simulated': "
            "the simulated UR over the virtual cell",
        )
        parser.add_argument(
            "--dry-run", action="store_true", help="--backend ur: check and print, move nothing"
        )
        parser.add_argument(
            "--move-to-start",
            action="store_true",
            help="--backend ur: moveJ to the start if the arm is not there (else the run stops)",
        )
        if name == "execute":
            parser.add_argument(
                "--log-dir",
                type=path_option,
                default=None,
                help="--backend ur: write each trial's raw log under DIR",
            )
        parser.set_defaults(handler=_dispatch(parser.get_default("handler"), run_ur))


def _dispatch(run_virtual: Any, run_ur: Any) -> Any:
    def handler(args: argparse.Namespace) -> CommandResult:
        if args.backend == "ur":
            if args.video is not None:
                raise BadInput("--video needs --backend virtual (the cell renders its physics)")
            return run_ur(args)
        for flag, given in (
            ("--robot-ip", args.robot_ip is not None),
            ("--dry-run", args.dry_run),
            ("--move-to-start", args.move_to_start),
            ("--log-dir", args.command == "execute" and args.log_dir is not None),
        ):
            if given:
                raise BadInput(f"{flag} needs --backend ur")
        return run_virtual(args)

    return handler


def _setup(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    from gompst.config import ConfigError
    from gompst.hardware.session import hardware_settings
    from gompst.robot.model import load_robot_from_params

    if args.log_dir is not None:
        check_output_dir(args.log_dir, "--log-dir")
    params = load_params_or_bad_input(args.params, HARDWARE_PARAM_GROUPS, args.regime)
    try:
        return params, load_robot_from_params(params), hardware_settings(params, args.robot_ip)
    except ConfigError as exc:
        raise BadInput(str(exc)) from None


def _run(open_cell: Any, fn: Any) -> tuple[Any, dict[str, Any] | None]:
    """``fn(cell)``; refusals → BadInput, aborts → the payload's ``aborted``."""
    from gompst.hardware.runs import DropStop
    from gompst.hardware.ur import GraspRefused, HardwareInputError, RunAborted

    try:
        return fn(open_cell.cell), None
    except (HardwareInputError, GraspRefused, DropStop) as exc:
        raise BadInput(str(exc)) from None
    except RunAborted as exc:
        return None, {
            "aborted": exc.kind,
            "message": str(exc),
            "log_dir": None if exc.log_dir is None else str(exc.log_dir),
        }
    finally:
        open_cell.close()


def run_lift_ur(args: argparse.Namespace) -> CommandResult:
    from gompst.cell.lift import CellInputError, LiftRequest, LiftRunner
    from gompst.hardware.runs import run_lift
    from gompst.hardware.session import open_ur_cell
    from gompst.hardware.ur import HardwareInputError

    params, robot, settings = _setup(args)
    request = LiftRequest(args.mass, args.angle_deg, args.a_max, args.j_max, args.seed)
    try:
        request.validate()
        runner = LiftRunner.from_params(robot, params)
        start = runner.setpoints(request, settings.period_s).q[0]
        cell = open_ur_cell(
            params, robot, settings, scene=runner.scene(request.mass_kg), start_q=start
        )
    except (CellInputError, HardwareInputError) as exc:
        raise BadInput(str(exc)) from None
    result, aborted = _run(
        cell,
        lambda c: run_lift(
            c, runner, request, args.log_dir, dry_run=args.dry_run, move_to_start=args.move_to_start
        ),
    )
    if aborted is not None:
        return CommandResult(aborted, EXIT_ABORTED)
    payload = result.to_dict()
    if args.dry_run:
        payload["plan"] = result.plan.describe()
    return CommandResult(payload, EXIT_OK)


def run_execute_ur(args: argparse.Namespace) -> CommandResult:
    from gompst.cell.commands import check_trajectory_for_problem
    from gompst.cell.executor import check_trajectory
    from gompst.cell.lift import CellInputError
    from gompst.cell.params import CellParams
    from gompst.hardware.runs import run_execution
    from gompst.hardware.session import open_ur_cell
    from gompst.hardware.ur import HardwareInputError
    from gompst.planner.trajectory import Trajectory, TrajectoryFileError
    from gompst.robot.model import BlockSpec

    params, robot, settings = _setup(args)
    problem = load_problem_or_bad_input(args.problem)
    try:
        traj = Trajectory.load(args.traj)
        check_trajectory(traj, robot)
    except (TrajectoryFileError, CellInputError) as exc:
        raise BadInput(f"{args.traj}: {exc}") from None
    check_trajectory_for_problem(traj, problem, robot, args.traj)
    cell_params = CellParams.from_config(params["cell"])
    try:
        from gompst.cell.scene import build_scene

        block = BlockSpec.steel(args.mass, problem.footprint_m, problem.density_kg_m3)
        scene = build_scene(robot, block, problem.obstacles, cell_params)
        cell = open_ur_cell(params, robot, settings, scene=scene, start_q=traj.q[0])
    except HardwareInputError as exc:
        raise BadInput(str(exc)) from None
    out, aborted = _run(
        cell,
        lambda c: run_execution(
            c,
            traj,
            args.mass,
            args.trials,
            cell_params.execute_hold_s,
            args.log_dir,
            name=Path(args.traj).stem,
            robot_name=str(params["robot"].get("name", "ur5")),
            dry_run=args.dry_run,
            move_to_start=args.move_to_start,
        ),
    )
    if aborted is not None:
        return CommandResult(aborted, EXIT_ABORTED)
    results, plan = out
    payload: dict[str, Any] = {
        "trials": len(results),
        "successes": sum(r.success for r in results),
        "drops": sum(r.outcome.value == "dropped" for r in results),
        "motion_time_s": round(traj.motion_time_s, 4),
        "outcomes": [r.to_dict() for r in results],
    }
    if args.dry_run:
        payload["plan"] = plan.describe()
    return CommandResult(payload, EXIT_OK)
