"""``gompst lift`` and ``gompst execute``: the virtual test cell from the command line.

``gompst lift --mass KG --angle-deg A --a-max X --j-max Y [--seed S] [--log-dir DIR]`` runs one
data-collection lift; last stdout line: ``failed``, ``t_fail_s`` (true separation time: grasp
lost, log clock), ``t_drop_s`` (drop confirmed), ``peak_specific_force`` (m/s²),
``motion_time_s``, ``log_dir``.

``gompst execute --traj TRAJ.npz --problem FILE --mass KG [--trials N] [--seed S]`` runs a
trajectory N times with per-trial randomisation; last stdout line: ``trials``, ``successes``,
``collisions``, ``drops``, ``torque_saturations``, ``motion_time_s`` and ``outcomes`` (one
object per trial). Exit 2 on bad input (mass or angle out of range, missing or malformed file,
trajectory outside the joint limits).

Both take ``--video OUT.mp4`` (options in :mod:`gompst.cell.video_commands`): the run (for
``execute``, trial ``--video-trial``) is rendered; the payload gains ``video``. Exit 2, with
the message, when no offscreen OpenGL backend is available (``MUJOCO_GL``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gompst.cell.video_commands import (
    add_video_arguments,
    render_execute_video,
    render_lift_video,
)
from gompst.cli import (
    EXIT_OK,
    BadInput,
    CommandResult,
    load_params_or_bad_input,
    load_problem_or_bad_input,
)

__all__ = ["register", "run_execute", "run_lift_command"]


REGIME_HELP = "the cell's regime (conf/cell/<name>; default: the first of experiment.regimes)"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "lift", help="one vertical lift in the virtual cell", description="One lift in the cell."
    )
    p.add_argument("--mass", required=True, type=float, help="block mass (kg)")
    p.add_argument("--angle-deg", required=True, type=float, help="grasp angle 0..90 (deg)")
    p.add_argument("--a-max", required=True, type=float, help="path acceleration limit (m/s²)")
    p.add_argument("--j-max", required=True, type=float, help="path jerk limit (m/s³)")
    p.add_argument("--seed", type=int, default=0, help="trial seed (randomisation, noise)")
    p.add_argument("--log-dir", type=Path, default=None, help="write the raw log under DIR")
    p.add_argument("--params", type=Path, default=None, help="params.yaml (default: the repo's)")
    p.add_argument("--regime", default=None, help=REGIME_HELP)
    add_video_arguments(p)
    p.set_defaults(handler=run_lift_command)

    e = subparsers.add_parser(
        "execute",
        help="run a trajectory in the virtual cell for N trials",
        description="Execute a trajectory file in the cell.",
    )
    e.add_argument("--traj", required=True, type=Path, help="trajectory file (.npz)")
    e.add_argument("--problem", required=True, type=Path, help="problem file (YAML)")
    e.add_argument("--mass", required=True, type=float, help="block mass (kg)")
    e.add_argument("--trials", type=int, default=5, help="number of trials")
    e.add_argument("--seed", type=int, default=0, help="base seed")
    e.add_argument("--params", type=Path, default=None, help="params.yaml (default: the repo's)")
    e.add_argument("--regime", default=None, help=REGIME_HELP)
    add_video_arguments(e, execute=True)
    e.set_defaults(handler=run_execute)


def _robot(params):
    from gompst.config import ConfigError
    from gompst.robot.model import load_robot

    try:
        return load_robot(params.robot, params.gripper)
    except ConfigError as exc:
        raise BadInput(str(exc)) from None


def run_lift_command(args: argparse.Namespace) -> CommandResult:
    from gompst.cell.lift import CellInputError, LiftRequest, LiftRunner
    from gompst.config import ConfigError

    params = load_params_or_bad_input(args.params, args.regime)
    request = LiftRequest(
        mass_kg=args.mass,
        grasp_angle_deg=args.angle_deg,
        a_max=args.a_max,
        j_max=args.j_max,
        seed=args.seed,
    )
    try:
        request.validate()
        runner = LiftRunner.from_params(_robot(params), params)
        result = runner.run(request, args.log_dir)
    except (CellInputError, ConfigError) as exc:
        raise BadInput(str(exc)) from None
    except OSError as exc:
        raise BadInput(f"--log-dir {args.log_dir}: {exc}") from None
    if args.video is not None:
        video = render_lift_video(args, runner, request, result)
    payload = {
        "failed": result.failed,
        "t_fail_s": result.t_fail_s,
        "t_drop_s": result.t_drop_s,
        "peak_specific_force": round(result.peak_specific_force, 4),
        "motion_time_s": round(result.motion_time_s, 4),
        "saturated_steps": result.saturated_steps,
        "log_dir": None if result.log_dir is None else str(result.log_dir),
    }
    if args.video is not None:
        payload["video"] = video
    return CommandResult(payload, EXIT_OK)


def run_execute(args: argparse.Namespace) -> CommandResult:
    from gompst.cell.executor import execute
    from gompst.cell.lift import CellInputError
    from gompst.config import ConfigError
    from gompst.planner.trajectory import Trajectory, TrajectoryFileError

    params = load_params_or_bad_input(args.params, args.regime)
    problem = load_problem_or_bad_input(args.problem)
    try:
        traj = Trajectory.load(args.traj)
    except TrajectoryFileError as exc:
        raise BadInput(str(exc)) from None
    if args.trials < 1:
        raise BadInput(f"--trials must be >= 1, got {args.trials}")
    if args.seed < 0:
        raise BadInput(f"--seed must be >= 0, got {args.seed}")
    try:
        results = execute(
            traj, _robot(params), params, args.mass, args.trials, args.seed, problem=problem
        )
    except (CellInputError, ConfigError) as exc:
        raise BadInput(f"{args.traj}: {exc}") from None
    outcomes = [r.to_dict() for r in results]
    payload = {
        "trials": len(results),
        "successes": sum(r.success for r in results),
        "collisions": sum(r.outcome.value == "collision" for r in results),
        "drops": sum(r.outcome.value == "dropped" for r in results),
        "torque_saturations": sum(r.outcome.value == "torque_saturation" for r in results),
        "motion_time_s": round(traj.motion_time_s, 4),
        "outcomes": outcomes,
    }
    if args.video is not None:
        payload["video"] = render_execute_video(
            args, traj, _robot(params), params, problem, results
        )
    return CommandResult(payload, EXIT_OK)
