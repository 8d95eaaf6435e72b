"""The ``--record FILE`` option shared by the benchmark scripts (not a benchmark itself).

A script calls :func:`add_record_argument` on its parser, :func:`start` before it measures and
:func:`write_record` with its JSON summary at the end. The file gets the summary plus what makes
the figures honest: the ``command`` (as typed from the repository root), the ``machine`` (CPU
model, cores, Python, the versions of the libraries that set the speed), the ``date`` (UTC,
start and end) and the 1/5/15-minute ``load_average`` before and after the run. The write is
atomic (``gompst.io.atomic_write_json``). ``benchmarks/README.md`` quotes these files (under
``results/benchmarks/``) through inline markers that ``tests/test_readme_figures.py`` checks.

Scripts import it as ``import record`` (``benchmarks/`` is on ``sys.path`` when a script in it
runs; ``benchmarks/tools/`` scripts add it).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import shlex
import sys
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
#: Distributions whose versions a benchmark's figures depend on (those installed are recorded).
LIBRARIES = (
    "numpy",
    "scipy",
    "torch",
    "cvxpy",
    "clarabel",
    "pin",
    "coal",
    "mujoco",
    "ruckig",
    "toppra",
    "ray",
)


def add_record_argument(parser: argparse.ArgumentParser, name: str) -> None:
    """``--record FILE``; ``name`` is the file benchmarks/README.md quotes."""
    parser.add_argument(
        "--record",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"also write the figures as JSON to FILE (benchmarks/README.md quotes "
        f"results/benchmarks/{name}.json)",
    )


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                return line.partition(":")[2].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict[str, Any]:
    """The machine and software a run's figures belong to."""
    libraries = {}
    for name in LIBRARIES:
        try:
            libraries[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return {
        "cpu_model": _cpu_model(),
        "cores": os.cpu_count(),
        "arch": platform.machine(),
        "system": f"{platform.system()} {platform.release()}",
        "python": f"{platform.python_implementation()} {platform.python_version()}",
        "libraries": libraries,
    }


def _now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")


@dataclass(frozen=True)
class Run:
    """When a run started and the load average then (see :func:`start`)."""

    started: str = field(default_factory=_now)
    load_before: tuple[float, float, float] = field(default_factory=os.getloadavg)


def start() -> Run:
    """Call before measuring."""
    return Run()


def command(argv: list[str] | None = None) -> str:
    """The command line as typed from the repository root: ``python benchmarks/….py …``."""
    argv = list(sys.argv if argv is None else argv)
    script = Path(argv[0]).resolve() if argv else Path("?")
    with contextlib.suppress(ValueError):
        argv[0] = str(script.relative_to(REPO))
    return shlex.join(["python", *argv])


def record(summary: dict, run: Run, argv: list[str] | None = None) -> dict:
    """``summary`` with the command, machine, dates and load averages added."""
    return {
        **summary,
        "command": command(argv),
        "machine": machine(),
        "date": {"started": run.started, "finished": _now()},
        "load_average": {"before": list(run.load_before), "after": list(os.getloadavg())},
    }


def write_record(
    path: Path | str | None, summary: dict, run: Run, argv: list[str] | None = None
) -> dict:
    """Write :func:`record` to ``path`` atomically (nothing if ``path`` is None); return it."""
    out = record(summary, run, argv)
    if path is not None:
        from gompst.io import atomic_write_json

        atomic_write_json(path, out)
    return out
