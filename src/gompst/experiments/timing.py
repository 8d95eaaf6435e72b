"""Measured wall time per DVC stage: run ``dvc repro`` and time each stage from its output.

    python -m gompst.experiments.timing [--out results/stage_times.json] [DVC REPRO ARGS...]

DVC prints ``Running stage 'NAME':`` when a stage starts and ``Updating lock file`` when it has
finished; the time between the two (monotonic clock) is the stage's wall time. Skipped stages
(``Stage 'NAME' didn't change, skipping``) are recorded as skipped. The JSON written holds the
stages in execution order, the total, the machine's CPU count and the command, and is what
``results/README.md`` quotes (see :func:`gompst.experiments.report.update_readme`).
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import re
import subprocess
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

logger = logging.getLogger(__name__)

_RUNNING = re.compile(r"^Running stage '([^']+)'")
_SKIPPED = re.compile(r"^Stage '([^']+)' didn't change, skipping")
_DONE = re.compile(r"^(Updating lock file|Use `dvc push`|To track the changes)")


def parse_stage_times(lines: Iterable[tuple[float, str]]) -> dict[str, Any]:
    """Stage wall times from ``(monotonic time [s], output line)`` pairs of a ``dvc repro``.

    Returns ``{"stages": [{"stage", "wall_time_s" | None, "skipped"}], "total_s"}``; a stage still
    running at the last line is closed at the last line's time.
    """
    stages: list[dict[str, Any]] = []
    current: tuple[str, float] | None = None
    first = last = None
    for t, line in lines:
        first = t if first is None else first
        last = t
        line = line.strip()
        if m := _RUNNING.match(line):
            if current is not None:
                stages.append(
                    {"stage": current[0], "wall_time_s": t - current[1], "skipped": False}
                )
            current = (m.group(1), t)
        elif (m := _SKIPPED.match(line)) is not None:
            stages.append({"stage": m.group(1), "wall_time_s": None, "skipped": True})
        elif _DONE.match(line) and current is not None:
            stages.append({"stage": current[0], "wall_time_s": t - current[1], "skipped": False})
            current = None
    if current is not None and last is not None:
        stages.append({"stage": current[0], "wall_time_s": last - current[1], "skipped": False})
    for s in stages:
        if s["wall_time_s"] is not None:
            s["wall_time_s"] = round(s["wall_time_s"], 1)
    total = 0.0 if first is None or last is None else round(last - first, 1)
    return {"stages": stages, "total_s": total}


def timed_repro(
    args: list[str], cwd: Path | str = ".", env: dict[str, str] | None = None, echo: bool = True
) -> dict[str, Any]:
    """Run ``dvc repro ARGS`` in ``cwd`` (environment ``env``), echoing its output to stderr if
    ``echo``; the parsed stage times plus ``output`` (the last 200 lines). Raises
    ``RuntimeError`` with the output's tail if DVC fails."""
    cmd = [sys.executable, "-m", "dvc", "repro", *args]
    start = time.monotonic()
    lines: list[tuple[float, str]] = [(start, "")]
    with subprocess.Popen(
        cmd,
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        bufsize=1,
    ) as proc:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append((time.monotonic(), line))
            if echo:
                sys.stderr.write(line)
        code = proc.wait()
    lines.append((time.monotonic(), ""))
    tail = "".join(line for _, line in lines[-200:])
    if code != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed with exit code {code}:\n{tail}")
    result = parse_stage_times(lines)
    result.update(
        output=tail,
        command=" ".join(["dvc", "repro", *args]),
        cpus=os.cpu_count(),
        machine=f"{platform.machine()} {platform.processor() or platform.system()}".strip(),
    )
    return result


def main(argv: list[str] | None = None) -> None:
    from gompst.io import atomic_write_json

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/stage_times.json")
    args, rest = parser.parse_known_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    result = timed_repro(rest)
    result.pop("output")
    atomic_write_json(args.out, result)
    logger.info("total %.1f s; stage times written to %s", result["total_s"], args.out)


if __name__ == "__main__":
    main()
