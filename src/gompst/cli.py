"""The ``gompst`` command.

Every subcommand prints one JSON object as its last stdout line and exits 0 on success, 2 on bad
input (a message on stderr naming the option, field or file) and 3 when a plan is infeasible; a
usage error of the command line itself also exits 2 and ends with the JSON line. Every numeric
option is parsed strictly (ASCII decimal, finite) and range-checked when the command line is
parsed (:data:`OPTION_RANGES`), and every output path is checked before any work starts. An
unexpected internal error exits 1 with the JSON line and a one-line message (the traceback with
``--verbose``). The subcommands live next to the library code they drive
(``gompst.planner.commands``, ``gompst.cell.commands``, ``gompst.hardware.commands``) and
register themselves here.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import re
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

EXIT_OK = 0
EXIT_INTERNAL_ERROR = 1
EXIT_BAD_INPUT = 2
EXIT_INFEASIBLE = 3

#: Accepted ranges of the numeric options: (low, high, low_open, high_open, unit). The mass range
#: is the UR5's rated payload (the cell's ``gompst.cell.lift.MASS_RANGE_KG``; a test keeps them
#: equal), a_max/j_max the cell's lift limits; ``trials`` is bounded because each trial is a
#: full MuJoCo run of the trajectory (≈ 1–3 s): 100 trials is minutes, not hours.
OPTION_RANGES: dict[str, tuple[float, float, bool, bool, str]] = {
    "mass": (0.05, 5.0, False, False, " kg"),
    "angle_deg": (0.0, 90.0, False, False, " deg"),
    "a_max": (0.0, 200.0, True, False, " m/s²"),
    "j_max": (0.0, 1.0e5, True, False, " m/s³"),
    "d_safe": (0.0, 1.0, False, True, ""),
    "t_step": (0.0, 1.0, True, False, " s"),
    "seed": (0, 2**63 - 1, False, False, ""),
    "trials": (1, 100, False, False, ""),
    # --video options (gompst.cell.video_commands)
    "fps": (1.0, 240.0, False, False, " frames/s"),
    "slow_motion": (1.0, 100.0, False, False, ""),
    "exaggeration": (1.0, 100.0, False, False, ""),
    "frame_px": (64, 4096, False, False, " px"),
    "video_trial": (0, 99, False, False, ""),
    # gompst serve
    "port": (0, 65535, False, False, ""),
}
_INTEGER = re.compile(r"[+-]?[0-9]+")


class BadInput(Exception):
    """Raised by a subcommand for invalid input; the message names the field or file."""


class GompstArgumentParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors keep the command's contract: the message on
    stderr, the JSON line ``{"error": ...}`` on stdout, exit 2."""

    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        print(json.dumps({"error": f"{self.prog}: {message}", "usage": True}, sort_keys=True))
        sys.exit(EXIT_BAD_INPUT)


def _interval(name: str) -> str:
    lo, hi, lo_open, hi_open, unit = OPTION_RANGES[name]
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}{unit}"


def _in_range(name: str, value: float) -> bool:
    lo, hi, lo_open, hi_open, _ = OPTION_RANGES[name]
    above = value > lo if lo_open else value >= lo
    below = value < hi if hi_open else value <= hi
    return above and below


def option_range_error(name: str, value: float) -> str | None:
    """Why ``value`` is not a valid ``name`` of :data:`OPTION_RANGES` (not finite, or outside
    the range: ``"must be in [0.05, 5] kg, got 7"``), or None if it is."""
    if not math.isfinite(value):
        return f"must be a finite number, got {value}"
    if not _in_range(name, value):
        return f"must be in {_interval(name)}, got {value:g}"
    return None


def number_option(name: str) -> Callable[[str], float]:
    """argparse ``type`` for a finite decimal number in ``OPTION_RANGES[name]``; argparse names
    the option in its message (``argument --mass: must be ...``)."""

    def parse(text: str) -> float:
        from gompst.inputfiles import parse_decimal

        try:
            value = parse_decimal(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a decimal number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
        if not _in_range(name, value):
            raise argparse.ArgumentTypeError(f"must be in {_interval(name)}, got {text}")
        return value

    parse.__name__ = name
    return parse


def integer_option(name: str) -> Callable[[str], int]:
    """argparse ``type`` for an integer in ``OPTION_RANGES[name]``."""

    def parse(text: str) -> int:
        if not _INTEGER.fullmatch(text.strip()):
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}")
        value = int(text)
        if not _in_range(name, value):
            raise argparse.ArgumentTypeError(f"must be in {_interval(name)}, got {text}")
        return value

    parse.__name__ = name
    return parse


def path_option(text: str) -> Path:
    """argparse ``type`` for a path: an empty (or blank) path is an error, not ``.``."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    if "\x00" in text:
        raise argparse.ArgumentTypeError("must not contain a NUL character")
    return Path(text)


def _probe_writable(directory: Path) -> str | None:
    """None if a file can be created in ``directory``; else the reason. Creating (and removing)
    a temporary file is the only test that holds for root and for read-only mounts alike."""
    try:
        fd, name = tempfile.mkstemp(prefix=".gompst-probe.", dir=directory)
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    os.unlink(name)
    return None


def check_output_file(path: Path, option: str) -> None:
    """Raise :class:`BadInput` unless ``path`` can be written as a file: not a directory, its
    parent an existing, writable directory. Call before the work that produces the file."""
    if path.is_dir():
        raise BadInput(f"{option} {path}: is a directory, expected a file path")
    if path.exists() and not path.is_file():
        raise BadInput(f"{option} {path}: exists and is not a regular file")
    parent = path.parent
    if not parent.exists():
        raise BadInput(f"{option} {path}: the folder {parent} does not exist")
    if not parent.is_dir():
        raise BadInput(f"{option} {path}: {parent} is not a folder")
    reason = _probe_writable(parent)
    if reason is not None:
        raise BadInput(f"{option} {path}: cannot write in {parent} ({reason})")


def check_output_dir(path: Path, option: str) -> None:
    """Raise :class:`BadInput` unless ``path`` is a writable folder or can be created as one in an
    existing, writable parent folder."""
    if path.exists():
        if not path.is_dir():
            raise BadInput(f"{option} {path}: exists and is not a folder")
        target = path
    else:
        target = path.parent
        if not target.is_dir():
            raise BadInput(f"{option} {path}: the parent folder {target} does not exist")
    reason = _probe_writable(target)
    if reason is not None:
        raise BadInput(f"{option} {path}: cannot write in {target} ({reason})")


class CommandResult:
    """What a subcommand returns: the JSON payload and the exit code."""

    def __init__(self, payload: dict[str, Any], exit_code: int = EXIT_OK) -> None:
        self.payload = payload
        self.exit_code = exit_code


Handler = Callable[[argparse.Namespace], CommandResult]


def params_path(path: Path | None) -> Path:
    """The ``--params`` file, or the repository's ``params.yaml``."""
    from gompst.config import REPO_ROOT

    return path if path is not None else REPO_ROOT / "params.yaml"


def load_params_or_bad_input(
    path: Path | None, groups: Sequence[str] = (), regime: str | None = None
):
    """The composed params (``params.yaml`` of the repository if ``path`` is None) as the view
    of ``regime`` (None: the headline regime, see :func:`gompst.config.regime_view`), with the
    config ``groups`` the command reads checked against the repository's params (every key
    present, of the same kind, finite, periods and limits positive: see
    :func:`gompst.config.check_params`); any error becomes :class:`BadInput` naming the file and
    the key."""
    from gompst.config import HEADLINE, ConfigError, check_params, load_params

    file = params_path(path)
    regime = HEADLINE if regime is None else regime
    try:
        params = load_params(file, regime=regime)
        # the repository's own params.yaml is its own reference: check it against the copy
        # just loaded instead of reading and composing the same file twice (~0.1 s per command)
        default = params_path(None)
        own = file.resolve() == default.resolve() if default.is_file() else False
        check_params(params, groups, file, reference=params if own else None, regime=regime)
    except ConfigError as exc:
        message = str(exc)
        raise BadInput(message if str(file) in message else f"--params {file}: {message}") from None
    return params


def load_problem_or_bad_input(path: Path | str):
    """A validated problem file; any problem with the file becomes :class:`BadInput`."""
    from gompst.problem import load_problem

    try:
        return load_problem(path)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        message = str(exc)
        raise BadInput(
            f"problem file {message}"
            if message.startswith(str(path))
            else f"problem file {path}: {message}"
        ) from None


# Subcommand modules, imported lazily so `gompst --help` stays fast.
# gompst.hardware.commands extends the cell's lift/execute (--backend ur): after the cell's.
SUBCOMMAND_MODULES = ("gompst.planner.commands", "gompst.cell.commands", "gompst.hardware.commands")


def build_parser() -> argparse.ArgumentParser:
    import importlib

    parser = GompstArgumentParser(prog="gompst", description=__doc__.splitlines()[0])
    parser.add_argument("--verbose", "-v", action="store_true", help="log progress to stderr")
    subparsers = parser.add_subparsers(dest="command", required=True)
    for module_name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            continue
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from gompst.gl import prefer_headless_gl
    from gompst.kernels import KernelPinError, pin_cpu_kernels

    prefer_headless_gl()  # before anything imports mujoco: `--video` renders offscreen
    # the pipeline's bytes on any x86-64 machine (gompst.kernels); a caller that loaded numpy
    # already (tests, notebooks) keeps its kernels
    with contextlib.suppress(KernelPinError):
        pin_cpu_kernels()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage error (JSON line already printed) or --help
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    handler: Handler = args.handler
    try:
        try:
            result = handler(args)
        except Exception as exc:
            # a value of the params file the command read. Looked up, not imported: a command
            # that never loaded gompst.config (omegaconf) cannot have raised its ConfigError,
            # and `gompst plan --server` stays light.
            config = sys.modules.get("gompst.config")
            if config is None or not isinstance(exc, config.ConfigError):
                raise
            file = params_path(getattr(args, "params", None))
            message = str(exc)
            raise BadInput(
                message if str(file) in message else f"--params {file}: {message}"
            ) from None
    except BadInput as exc:
        print(f"gompst {args.command}: error: {exc}", file=sys.stderr)
        result = CommandResult({"error": str(exc)}, EXIT_BAD_INPUT)
    except Exception as exc:  # the contract holds even for a bug: one message, the JSON line
        if args.verbose:
            logging.getLogger("gompst").exception("internal error")
        message = f"internal error {type(exc).__name__}: {exc}"
        print(
            f"gompst {args.command}: {message} (please report; --verbose shows the traceback)",
            file=sys.stderr,
        )
        result = CommandResult({"error": message, "internal": True}, EXIT_INTERNAL_ERROR)
    print(json.dumps(result.payload, sort_keys=True))
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())
