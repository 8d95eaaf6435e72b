"""``gompst plan``: plan one problem file with one preset and write the trajectory (.npz);
``gompst serve``: the same plans from a warm process over local HTTP (docs/serve.md).

Last stdout line (JSON): ``feasible``, ``motion_time_s``, ``compute_time_s``, ``horizon``,
``t_step``, ``qp_solves`` (+ ``status``, ``reason``, ``worst_violation``, ``iterations``,
``planner``, ``warm_start``, ``out``). Exit 0 when feasible, 2 on bad input (malformed problem
file, goal out of reach, start outside the joint limits, model file missing or for another
``t_step`` …), 3 when infeasible (e.g. goal in collision, no feasible horizon). An option that
does not apply to the preset is an error (``--d-safe`` is GOMP-ST's alone; ``jgomp`` takes no
``--model``), and ``--out`` is checked before the plan is computed.

``--server URL`` sends the plan to a running ``gompst serve`` instead
(:mod:`gompst.planner.client`: same options, output, ``--out`` and exit codes, plus
``exit_code`` in the JSON). Both paths go through :func:`plan_options`, which turns checked
options and the loaded :class:`PlanResources` into the payload.
"""

from __future__ import annotations

import argparse
import logging
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gompst.cli import (
    EXIT_INFEASIBLE,
    EXIT_OK,
    BadInput,
    CommandResult,
    check_output_file,
    integer_option,
    load_params_or_bad_input,
    load_problem_or_bad_input,
    number_option,
    params_path,
    path_option,
)

log = logging.getLogger(__name__)

__all__ = [
    "PlanOptions",
    "PlanOutcome",
    "PlanResources",
    "check_preset_options",
    "plan_options",
    "register",
    "run_plan",
    "run_serve",
]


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
    p.add_argument(
        "--warm-start",
        type=path_option,
        default=None,
        help="learned warm start (.pt, the warmstart stage's; gompst only; docs/warm-start.md)",
    )
    p.add_argument("--out", required=True, type=path_option, help="trajectory file to write (.npz)")
    p.add_argument(
        "--server",
        default=None,
        metavar="URL",
        help="plan on a running `gompst serve` at URL (e.g. http://127.0.0.1:8765)",
    )
    p.set_defaults(handler=run_plan)

    s = subparsers.add_parser(
        "serve",
        help="keep the planner loaded and answer plan requests over local HTTP",
        description=(
            "Warm planning service: POST /plan (a JSON request with gompst plan's options), "
            "GET /health, POST /shutdown. See docs/serve.md."
        ),
    )
    s.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    s.add_argument(
        "--port",
        type=integer_option("port"),
        default=8765,
        help="TCP port (default 8765; 0: a free port, printed on the ready line)",
    )
    s.add_argument(
        "--params", type=path_option, default=None, help="params.yaml (default: the repo's)"
    )
    s.add_argument(
        "--warm-start",
        type=path_option,
        default=None,
        help="learned warm start (.pt, the warmstart stage's; gompst only; docs/warm-start.md)",
    )
    s.set_defaults(handler=run_serve)


#: Config groups ``gompst plan`` reads (checked against the repository's params first).
PLAN_PARAM_GROUPS = ("robot", "gripper", "object", "planner")


def _cli_option(name: str) -> str:
    return "--" + name.replace("_", "-")


def check_preset_options(
    planner: str,
    model: Path | None,
    d_safe: float | None,
    spell: Callable[[str], str] = _cli_option,
) -> None:
    """Raise :class:`BadInput` for an option the chosen preset does not use (it would be ignored
    silently otherwise) or a required one it lacks; ``spell`` names an option in the message
    (``--d-safe`` on the command line, ``request field 'd_safe'`` for the service)."""
    if d_safe is not None and planner != "gompst":
        raise BadInput(f"{spell('d_safe')} applies to the gompst preset only, not {planner}")
    if model is not None and planner in ("jgomp", "uod-toppra"):
        raise BadInput(
            f"{spell('model')} does not apply to {planner} (it has no suction constraint)"
        )
    if model is None and planner == "gompst":
        raise BadInput(f"{spell('model')} is required for gompst (the learned model file, .pt)")


@dataclass(frozen=True)
class PlanOptions:
    """The options of one ``gompst plan`` (or one request to ``gompst serve``), parsed and
    range-checked: ``problem`` a validated :class:`gompst.problem.Problem`, ``planner`` a preset
    name, ``model`` the model file, ``mass`` (kg), ``d_safe``, ``t_step`` (s) — None: the
    params' default — and ``out`` the trajectory file to write (None: not written)."""

    problem: Any
    planner: str
    model: Path | None = None
    mass: float | None = None
    d_safe: float | None = None
    t_step: float | None = None
    out: Path | None = None


@dataclass
class PlanResources:
    """What every plan needs besides its options, loaded once: the params (``params_file``),
    the ``planner`` settings, the robot, the default mass (kg) and control period (s), the
    compiled QPs (``qp_cache``) and the loaded suction models (``models``). A fresh
    ``gompst plan`` loads one per process; ``gompst serve`` keeps one for its lifetime.
    ``warm_start``: the learned warm start (:class:`gompst.planner.warmstart.LearnedWarmStart`)
    used where it applies; None plans cold. Not thread-safe (the QPs carry solver state)."""

    params_file: Path
    params: Any
    settings: Any
    robot: Any
    default_mass_kg: float
    control_period_s: float
    qp_cache: Any
    models: Any
    warm_start: Any = None

    @classmethod
    def load(cls, params: Path | None = None, warm_start: Path | None = None) -> PlanResources:
        """Load ``params`` (None: the repository's ``params.yaml``), checked like every
        command's, and the ``warm_start`` file if given; raises :class:`BadInput` naming the
        file and the key or field."""
        from gompst.config import ConfigError, settings
        from gompst.planner import PlannerSettings, QPCache
        from gompst.planner.models import ModelCache
        from gompst.robot.model import ObjectSettings, RobotSettings, load_robot_from_params

        file = params_path(params)
        loaded = load_params_or_bad_input(params, PLAN_PARAM_GROUPS)
        try:
            planner = settings(loaded, "planner", PlannerSettings)
            mass = settings(loaded, "object", ObjectSettings).default_mass_kg
            period = settings(loaded, "robot", RobotSettings).control_period_s
            robot = load_robot_from_params(loaded)
        except ConfigError as exc:
            raise BadInput(str(exc)) from None
        learned = None
        if warm_start is not None:
            from gompst.learn.modelfile import ModelFileError
            from gompst.planner.warmstart import LearnedWarmStart

            try:
                learned = LearnedWarmStart.load(warm_start)
            except ModelFileError as exc:
                raise BadInput(f"--warm-start {exc}") from None
        return cls(file, loaded, planner, robot, mass, period, QPCache(), ModelCache(), learned)


@dataclass
class PlanOutcome:
    """:func:`plan_options`' answer: the command's ``result`` (payload and exit code) and the
    planned ``trajectory`` (a :class:`gompst.planner.Trajectory`; None when infeasible)."""

    result: CommandResult
    trajectory: Any = None


def plan_options(options: PlanOptions, resources: PlanResources) -> PlanOutcome:
    """Plan ``options`` with ``resources``: the one path from checked inputs to the JSON payload
    of ``gompst plan`` (see the module docstring for its keys), shared by the command and the
    service. Writes ``options.out`` atomically when the plan is feasible (exit 0; 3 when
    infeasible). Raises :class:`BadInput` for bad input (a ``t_step`` that is not a multiple of
    the control period, an unreachable goal, a model file for another ``t_step`` …). The
    caller checks the preset options and ``out`` first (:func:`check_preset_options`,
    :func:`gompst.cli.check_output_file`)."""
    from gompst.planner import PlanInputError, PlanRequest, plan

    mass = options.mass if options.mass is not None else resources.default_mass_kg
    t_step = options.t_step if options.t_step is not None else resources.settings.t_step_s
    period = resources.control_period_s
    ratio = t_step / period
    # before planning: a wrong --t-step is a usage error, not a planner failure
    if options.t_step is not None and (round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6):
        raise BadInput(
            f"--t-step {t_step} s is not a whole multiple of the control period {period} s"
        )
    request = PlanRequest(
        problem=options.problem,
        planner=options.planner,
        mass_kg=mass,  # J-GOMP too: the held block's collision geometry
        model_path=options.model,
        d_safe=options.d_safe,  # None: planner.d_safe (GOMP-ST)
        t_step_s=t_step,
    )
    try:
        result = plan(
            request,
            resources.robot,
            resources.settings,
            cache=resources.qp_cache,
            models=resources.models,
            warm_start=resources.warm_start,
        )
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
        "planner": options.planner,
        "warm_start": None if result.warm_start is None else result.warm_start.to_json(),
        "out": None,
    }
    if not result.feasible:
        return PlanOutcome(CommandResult(payload, EXIT_INFEASIBLE))
    if options.out is not None:
        try:
            result.trajectory.save(options.out)
        except OSError as exc:  # checked before planning; the folder can still vanish meanwhile
            raise BadInput(f"--out {options.out}: cannot write ({exc.strerror or exc})") from None
        payload["out"] = str(options.out)
    return PlanOutcome(CommandResult(payload, EXIT_OK), result.trajectory)


def run_plan(args: argparse.Namespace) -> CommandResult:
    if args.server is not None:
        from gompst.planner.client import plan_remote

        return plan_remote(args)
    check_preset_options(args.planner, args.model, args.d_safe)
    check_output_file(args.out, "--out")
    resources = PlanResources.load(args.params, args.warm_start)
    problem = load_problem_or_bad_input(args.problem)
    options = PlanOptions(
        problem, args.planner, args.model, args.mass, args.d_safe, args.t_step, args.out
    )
    return plan_options(options, resources).result


def run_serve(args: argparse.Namespace) -> CommandResult:
    """``gompst serve``: load the resources, print the ready line, plan requests until SIGTERM,
    SIGINT or ``POST /shutdown`` (:mod:`gompst.planner.service`)."""
    import json
    import signal
    import threading

    from gompst.planner.service import PlanServer, PlanService

    service = PlanService(PlanResources.load(args.params, args.warm_start))
    try:
        server = PlanServer(service, args.host, args.port)
    except OSError as exc:
        service.close()
        raise BadInput(
            f"--host {args.host} --port {args.port}: cannot listen ({exc.strerror or exc})"
        ) from None
    stop = server.stop_requested
    stopped_by: list[str] = []

    def on_signal(signum: int, _frame: Any) -> None:
        stopped_by.append(signal.Signals(signum).name)
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGTERM, signal.SIGINT)}
    thread = threading.Thread(target=server.serve_forever, name="gompst-serve", daemon=True)
    thread.start()
    try:
        # the ready line: a client (or a test) reads the URL from it; the last line is the result
        print(json.dumps({"ready": True, "url": server.url, "pid": os.getpid()}), flush=True)
        while not stop.wait(0.5):  # a timed wait lets the signal handlers run promptly
            pass
    finally:
        server.stop()  # stop accepting, finish the plan in progress, answer every open request
        thread.join()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    payload = service.health()
    payload.update(
        ready=False, url=server.url, stopped_by=stopped_by[0] if stopped_by else "POST /shutdown"
    )
    return CommandResult(payload, EXIT_OK)
