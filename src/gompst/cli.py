"""The ``gompst`` command.

Every subcommand prints one JSON object as its last stdout line and exits 0 on success, 2 on bad
input (a message on stderr naming the field or file) and 3 when a plan is infeasible. The
subcommands live next to the library code they drive (``gompst.planner.commands``,
``gompst.cell.commands``) and register themselves here.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_INFEASIBLE = 3


class BadInput(Exception):
    """Raised by a subcommand for invalid input; the message names the field or file."""


class CommandResult:
    """What a subcommand returns: the JSON payload and the exit code."""

    def __init__(self, payload: dict[str, Any], exit_code: int = EXIT_OK) -> None:
        self.payload = payload
        self.exit_code = exit_code


Handler = Callable[[argparse.Namespace], CommandResult]


def load_params_or_bad_input(path: Path | None, regime: str | None = None):
    """The composed params (``params.yaml`` of the repository if ``path`` is None) as the view
    of ``regime`` (None: the headline regime, see :func:`gompst.config.regime_view`); a
    configuration error becomes :class:`BadInput` (exit 2)."""
    from gompst.config import HEADLINE, REPO_ROOT, ConfigError, load_params

    try:
        return load_params(
            path if path is not None else REPO_ROOT / "params.yaml",
            regime=HEADLINE if regime is None else regime,
        )
    except ConfigError as exc:
        raise BadInput(str(exc)) from None


def load_problem_or_bad_input(path: Path | str):
    """A validated problem file; any problem with the file becomes :class:`BadInput`."""
    from gompst.experiments.problems import load_problem

    try:
        return load_problem(path)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise BadInput(f"problem file {path}: {exc}") from None


# Subcommand modules, imported lazily so `gompst --help` stays fast.
SUBCOMMAND_MODULES = ("gompst.planner.commands", "gompst.cell.commands")


def build_parser() -> argparse.ArgumentParser:
    import importlib

    parser = argparse.ArgumentParser(prog="gompst", description=__doc__.splitlines()[0])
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
    from gompst.cell.gl import prefer_headless_gl

    prefer_headless_gl()  # before anything imports mujoco: `--video` renders offscreen
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    handler: Handler = args.handler
    try:
        result = handler(args)
    except BadInput as exc:
        print(f"gompst {args.command}: error: {exc}", file=sys.stderr)
        result = CommandResult({"error": str(exc)}, EXIT_BAD_INPUT)
    print(json.dumps(result.payload, sort_keys=True))
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())
