"""The ``--video`` options of ``gompst lift`` and ``gompst execute``.

``--video OUT.mp4`` renders the run (``execute``: trial ``--video-trial``, default 0) after the
ordinary run has been reported: the same trial is run again with a recorder (the cell is
deterministic, and the rendered trial's outcome is checked to equal the reported one), drawn
by :mod:`gompst.cell.video` and written as H.264 mp4. ``--still OUT.png`` also writes a
multi-exposure still. ``execute --model MODEL.pt`` adds the learned g_θ along the trajectory
to the plot (``--d-safe`` draws the threshold). The payload gains ``video``: the file, frame
count, fps, size, slow-motion factor. No offscreen GL backend: exit 2 naming ``MUJOCO_GL``.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from gompst.cli import BadInput, check_output_file, integer_option, number_option, path_option

__all__ = [
    "add_video_arguments",
    "check_video_arguments",
    "render_execute_video",
    "render_lift_video",
]


def add_video_arguments(parser: argparse.ArgumentParser, execute: bool = False) -> None:
    """The ``--video`` options; numbers parsed strictly in :data:`gompst.cli.OPTION_RANGES`."""
    group = parser.add_argument_group("video (offscreen MuJoCo rendering, MUJOCO_GL)")
    group.add_argument("--video", type=path_option, default=None, help="render the run to OUT.mp4")
    group.add_argument("--still", type=path_option, default=None, help="with --video: also OUT.png")
    group.add_argument(
        "--slow-motion",
        type=number_option("slow_motion"),
        default=2.0,
        help="slow-motion factor (1: real time), 1..100",
    )
    group.add_argument(
        "--fps", type=number_option("fps"), default=30.0, help="frames per second, 1..240"
    )
    group.add_argument(
        "--width", type=integer_option("frame_px"), default=480, help="view width (px, even)"
    )
    group.add_argument(
        "--height", type=integer_option("frame_px"), default=360, help="view height (px, even)"
    )
    group.add_argument(
        "--exaggeration",
        type=number_option("exaggeration"),
        default=5.0,
        help="drawn lip deflection factor, 1..100",
    )
    group.add_argument("--no-closeup", action="store_true", help="no gripper close-up inset")
    if execute:
        group.add_argument(
            "--video-trial", type=integer_option("video_trial"), default=0, help="trial to render"
        )
        group.add_argument(
            "--model", type=path_option, default=None, help="learned model (.pt): g_θ"
        )
        group.add_argument(
            "--d-safe", type=number_option("d_safe"), default=None, help="threshold drawn with g_θ"
        )


def check_video_arguments(args: argparse.Namespace, trials: int | None = None) -> None:
    """Raise :class:`BadInput` before any work for video options that cannot be honoured: a
    ``--still``/``--model``/``--d-safe`` without ``--video`` (it would be ignored), a wrong file
    suffix, an output path that cannot be written, a ``--video-trial`` beyond ``trials``."""
    if args.video is None:
        for option in ("still", "model", "d_safe"):
            if getattr(args, option, None) is not None:
                flag = "--" + option.replace("_", "-")
                raise BadInput(f"{flag} applies only with --video")
        return
    if args.video.suffix.lower() != ".mp4":
        raise BadInput(f"--video {args.video}: the file must end in .mp4")
    check_output_file(args.video, "--video")
    if args.still is not None:
        if args.still.suffix.lower() != ".png":
            raise BadInput(f"--still {args.still}: the file must end in .png")
        check_output_file(args.still, "--still")
    if getattr(args, "d_safe", None) is not None and args.model is None:
        raise BadInput("--d-safe applies only with --model (the threshold drawn with g_θ)")
    if trials is not None and args.video_trial >= trials:
        raise BadInput(f"--video-trial must be in [0, {trials - 1}], got {args.video_trial}")


def _settings(args: argparse.Namespace):
    from gompst.cell.video import MediaInputError, VideoSettings

    if args.video.suffix.lower() != ".mp4":
        raise BadInput(f"--video {args.video}: the file must end in .mp4")
    if args.still is not None and args.still.suffix.lower() != ".png":
        raise BadInput(f"--still {args.still}: the file must end in .png")
    settings = VideoSettings(
        width=args.width,
        height=args.height,
        panel_height=max(2 * round(0.3 * args.height), 160),
        fps=args.fps,
        slow_motion=args.slow_motion,
        exaggeration=args.exaggeration,
        closeup=not args.no_closeup,
    )
    try:
        settings.validate()
    except MediaInputError as exc:
        raise BadInput(f"--video: {exc}") from None
    return settings


def _render(footage: Any, args: argparse.Namespace, settings: Any) -> dict[str, Any]:
    from gompst.cell.render import GLUnavailable
    from gompst.cell.video import render_still, render_video

    try:
        info = render_video([footage], args.video, settings).to_dict()
        if args.still is not None:
            info["still"] = str(render_still(footage, args.still, settings))
    except GLUnavailable as exc:
        raise BadInput(str(exc)) from None
    except OSError as exc:
        raise BadInput(f"--video {args.video}: {exc}") from None
    info["t_fail_s"] = footage.t_fail_s
    info["exaggeration"] = settings.exaggeration
    return info


def _same_run(reported: Any, rendered: Any) -> None:
    """The rendered trial must be the reported one (the recorder only reads)."""
    same_fail = (reported.t_fail_s is None and rendered.t_fail_s is None) or (
        reported.t_fail_s is not None
        and rendered.t_fail_s is not None
        and math.isclose(reported.t_fail_s, rendered.t_fail_s, abs_tol=1e-12)
    )
    if reported.outcome != rendered.outcome or not same_fail:
        raise RuntimeError(
            f"the rendered run differs from the reported one: {rendered} vs {reported}"
        )


def render_execute_video(
    args: argparse.Namespace,
    traj: Any,
    robot: Any,
    params: Any,
    problem: Any,
    results: list[Any],
) -> dict[str, Any]:
    """Render trial ``args.video_trial`` of an ``execute`` run; the payload's ``video``."""
    from gompst.cell.executor import Executor
    from gompst.cell.params import CellParams
    from gompst.cell.video import Trace, record_trial
    from gompst.constraints.learned import g_along_trajectory

    settings = _settings(args)
    trial = args.video_trial
    if not 0 <= trial < len(results):
        raise BadInput(f"--video-trial must be in [0, {len(results) - 1}], got {trial}")
    g_theta = None
    if args.model is not None:
        from gompst.learn.modelfile import ModelFileError

        if args.d_safe is not None and not 0.0 < args.d_safe < 1.0:
            raise BadInput(f"--d-safe must be in (0, 1), got {args.d_safe}")
        try:
            g = g_along_trajectory(robot, args.model, args.mass, traj, args.d_safe or 0.5)
            g_theta = Trace(traj.times_s, g)
        except (ModelFileError, OSError, ValueError) as exc:
            raise BadInput(f"--model {args.model}: {exc}") from None
    cell = CellParams.from_config(params["cell"])
    executor = Executor(
        robot,
        cell,
        problem.obstacles,
        problem.footprint_m,
        problem.density_kg_m3,
        hold_s=cell.execute_hold_s,
    )
    label = f"{args.traj.name}, {args.mass:g} kg, trial {trial}"
    result, footage = record_trial(
        executor,
        traj,
        args.mass,
        trial,
        args.seed,
        settings,
        label,
        g_theta,
        args.d_safe if g_theta is not None else None,
    )
    _same_run(results[trial], result)
    return {"trial": trial, **_render(footage, args, settings)}


def render_lift_video(
    args: argparse.Namespace, runner: Any, request: Any, reported: Any
) -> dict[str, Any]:
    """Render the lift of ``request`` (run again with a recorder); the payload's ``video``."""
    from gompst.cell.video import record_lift

    settings = _settings(args)
    result, footage = record_lift(runner, request, settings)
    if result.failed != reported.failed or result.t_fail_s != reported.t_fail_s:
        raise RuntimeError("the rendered lift differs from the reported one")
    return _render(footage, args, settings)
