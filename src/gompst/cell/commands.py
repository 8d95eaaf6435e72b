"""``gompst lift`` and ``gompst execute``: the virtual test cell from the command line.

``gompst lift --mass KG --angle-deg A --a-max X --j-max Y [--seed S] [--log-dir DIR]`` runs one
data-collection lift; last stdout line: ``failed``, ``t_fail_s`` (true separation time: grasp
lost, log clock), ``t_drop_s`` (drop confirmed), ``peak_specific_force`` (m/s²),
``motion_time_s``, ``log_dir``.

``gompst execute --traj TRAJ.npz --problem FILE --mass KG [--trials N] [--seed S]`` runs a
trajectory N times with per-trial randomisation; last stdout line: ``trials``, ``successes``,
``collisions``, ``drops``, ``torque_saturations``, ``motion_time_s`` and ``outcomes`` (one
object per trial). Exit 2 on bad input (mass or angle out of range, missing or malformed file,
trajectory outside the joint limits, a trajectory that does not start at the problem's start, a
``t_step`` that is not a multiple of the control period, a step faster than the joint speed
limits allow). ``--trials`` is at most 100 (each trial is a full simulation).

Both take ``--video OUT.mp4`` (options in :mod:`gompst.cell.video_commands`): the run (for
``execute``, trial ``--video-trial``) is rendered; the payload gains ``video``. Exit 2, with
the message, when no offscreen OpenGL backend is available (``MUJOCO_GL``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gompst.cell.video_commands import (
    add_video_arguments,
    check_video_arguments,
    render_execute_video,
    render_lift_video,
)
from gompst.cli import (
    EXIT_OK,
    BadInput,
    CommandResult,
    check_output_dir,
    integer_option,
    load_params_or_bad_input,
    load_problem_or_bad_input,
    number_option,
    path_option,
)

__all__ = ["check_trajectory_for_problem", "register", "run_execute", "run_lift_command"]

#: Config groups the cell commands read (checked against the repository's params first).
CELL_PARAM_GROUPS = ("robot", "gripper", "object", "cell")
#: How far the trajectory's first waypoint may be from the problem's ``start_q`` [rad]: a
#: planned trajectory starts exactly there; 1 mrad leaves room for a rounded hand-made one.
START_TOLERANCE_RAD = 1e-3
#: Longest trajectory ``gompst execute`` runs [s]: every trial simulates it at the cell's 1 ms
#: step; the paper's motions last 1–2 s, the planner's horizon ends at 6 s.
MAX_MOTION_TIME_S = 60.0
REGIME_HELP = "the cell's regime (conf/cell/<name>; default: the first of experiment.regimes)"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "lift", help="one vertical lift in the virtual cell", description="One lift in the cell."
    )
    p.add_argument(
        "--mass", required=True, type=number_option("mass"), help="block mass (kg), 0.05..5"
    )
    p.add_argument(
        "--angle-deg", required=True, type=number_option("angle_deg"), help="grasp angle 0..90"
    )
    p.add_argument(
        "--a-max",
        required=True,
        type=number_option("a_max"),
        help="path acceleration limit (m/s²), (0, 200]",
    )
    p.add_argument(
        "--j-max", required=True, type=number_option("j_max"), help="path jerk limit (m/s³)"
    )
    p.add_argument("--seed", type=integer_option("seed"), default=0, help="trial seed (>= 0)")
    p.add_argument("--log-dir", type=path_option, default=None, help="write the raw log under DIR")
    p.add_argument(
        "--params", type=path_option, default=None, help="params.yaml (default: the repo's)"
    )
    p.add_argument("--regime", default=None, help=REGIME_HELP)
    add_video_arguments(p)
    p.set_defaults(handler=run_lift_command)

    e = subparsers.add_parser(
        "execute",
        help="run a trajectory in the virtual cell for N trials",
        description="Execute a trajectory file in the cell.",
    )
    e.add_argument("--traj", required=True, type=path_option, help="trajectory file (.npz)")
    e.add_argument("--problem", required=True, type=path_option, help="problem file (YAML)")
    e.add_argument(
        "--mass", required=True, type=number_option("mass"), help="block mass (kg), 0.05..5"
    )
    e.add_argument(
        "--trials", type=integer_option("trials"), default=5, help="number of trials, 1..100"
    )
    e.add_argument("--seed", type=integer_option("seed"), default=0, help="base seed (>= 0)")
    e.add_argument(
        "--params", type=path_option, default=None, help="params.yaml (default: the repo's)"
    )
    e.add_argument("--regime", default=None, help=REGIME_HELP)
    add_video_arguments(e, execute=True)
    e.set_defaults(handler=run_execute)


def _robot(params):
    from gompst.config import ConfigError
    from gompst.robot.model import load_robot_from_params

    try:
        return load_robot_from_params(params)
    except ConfigError as exc:
        raise BadInput(str(exc)) from None


def run_lift_command(args: argparse.Namespace) -> CommandResult:
    from gompst.cell.lift import CellInputError, LiftRequest, LiftRunner
    from gompst.config import ConfigError

    if args.log_dir is not None:
        check_output_dir(args.log_dir, "--log-dir")
    check_video_arguments(args)
    params = load_params_or_bad_input(args.params, CELL_PARAM_GROUPS, args.regime)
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
    from gompst.cell.executor import check_trajectory, execute
    from gompst.cell.lift import CellInputError
    from gompst.config import ConfigError
    from gompst.planner.trajectory import Trajectory, TrajectoryFileError

    check_video_arguments(args, args.trials)
    params = load_params_or_bad_input(args.params, CELL_PARAM_GROUPS, args.regime)
    problem = load_problem_or_bad_input(args.problem)
    try:
        traj = Trajectory.load(args.traj)
    except TrajectoryFileError as exc:
        raise BadInput(str(exc)) from None
    robot = _robot(params)
    try:
        check_trajectory(traj, robot)  # the limits first: the most specific message
    except CellInputError as exc:
        raise BadInput(f"{args.traj}: {exc}") from None
    check_trajectory_for_problem(traj, problem, robot, args.traj)
    try:
        results = execute(traj, robot, params, args.mass, args.trials, args.seed, problem=problem)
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
        payload["video"] = render_execute_video(args, traj, robot, params, problem, results)
    return CommandResult(payload, EXIT_OK)


def check_trajectory_for_problem(traj, problem, robot, path: Path | str) -> None:
    """Raise :class:`BadInput` naming the trajectory file and field unless ``traj`` fits
    ``problem`` and ``robot``: the first waypoint is the problem's ``start_q`` (within
    :data:`START_TOLERANCE_RAD`), ``t_step`` is a whole multiple of the control period (the cell
    plays setpoints at that period), and no step between waypoints moves a joint further than its
    speed limit allows in one ``t_step`` (the tolerance of the cell's own speed check)."""
    import numpy as np  # here, not at the top: `gompst --help` and `plan --server` stay light

    from gompst.cell.executor import VELOCITY_TOLERANCE

    if traj.motion_time_s > MAX_MOTION_TIME_S:
        raise BadInput(
            f"{path}: the trajectory lasts {traj.motion_time_s:.1f} s, longer than the "
            f"{MAX_MOTION_TIME_S:g} s gompst execute runs (fields 't_step' and 'q')"
        )
    start_error = np.abs(traj.q[0] - np.asarray(problem.start_q, dtype=float))
    j = int(np.argmax(start_error))
    if start_error[j] > START_TOLERANCE_RAD:
        raise BadInput(
            f"{path}: field 'q': the first waypoint is not the problem's start_q (joint {j}: "
            f"{traj.q[0, j]:.6f} rad vs {problem.start_q[j]:.6f} rad, more than "
            f"{START_TOLERANCE_RAD} rad apart)"
        )
    period = robot.control_period_s
    ratio = traj.t_step_s / period
    if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6:
        raise BadInput(
            f"{path}: field 't_step': {traj.t_step_s} s is not a whole multiple of the control "
            f"period {period} s"
        )
    step_limit = robot.qd_max * traj.t_step_s * (1.0 + VELOCITY_TOLERANCE) + 1e-9
    steps = np.abs(np.diff(traj.q, axis=0))
    bad = np.argwhere(steps > step_limit)
    if len(bad):
        k, j = (int(v) for v in bad[0])
        raise BadInput(
            f"{path}: field 'q': joint {j} moves {steps[k, j]:.4f} rad between waypoints {k} and "
            f"{k + 1}, more than its speed limit allows in {traj.t_step_s} s "
            f"({step_limit[j]:.4f} rad)"
        )
