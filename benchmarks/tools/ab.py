"""Interleaved A/B of a benchmark script: an older commit against the work tree, run alternately.

This VM's speed drifts by 20 % and more within an hour, so figures measured at different times do
not compare; runs that alternate within the same minutes do. The base commit is checked out in a
temporary ``git worktree`` whose ``data/`` links to this checkout's (trained models, analytic
fits), and runs with ``PYTHONPATH=<worktree>/src`` under this checkout's interpreter, so both sides
see the same models, packages and machine. Both sides run the work tree's copy of the script
(the same harness; a script newer than the base commit works too), which must end its output
with a JSON summary holding ``presets → {median_plan_s}`` (``benchmarks/planner.py`` and
``benchmarks/planner_table.py`` do). Prints, per preset, the median plan time of each run, base
first. The worktree is removed afterwards. Not one of
``make bench``'s scripts (it lives below ``benchmarks/``).

    .venv/bin/python benchmarks/tools/ab.py --base d42b6b0 [--runs 2]
        [--script benchmarks/planner.py] [-- --repeats 3 --presets gompst --mass 1.7]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def run_side(tree: Path, script: str, extra: list[str]) -> dict:
    """One run of the work tree's ``script`` against ``tree``'s code (its ``src`` and
    ``params.yaml``); the script's last stdout line is the JSON summary."""
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    out = subprocess.run(
        [sys.executable, str(REPO / script), *extra],
        cwd=tree,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="commit to compare the work tree against")
    ap.add_argument("--runs", type=int, default=2, help="alternating runs per side")
    ap.add_argument("--script", default="benchmarks/planner.py")
    ap.add_argument("extra", nargs=argparse.REMAINDER, help="arguments for the script (after --)")
    args = ap.parse_args()
    extra = args.extra[1:] if args.extra[:1] == ["--"] else args.extra
    with tempfile.TemporaryDirectory(prefix="gompst-ab-") as tmp:
        base_tree = Path(tmp) / "base"
        subprocess.run(
            ["git", "worktree", "add", "--detach", str(base_tree), args.base],
            cwd=REPO,
            check=True,
            capture_output=True,
        )
        try:
            (base_tree / "data").symlink_to(REPO / "data", target_is_directory=True)
            medians: dict[str, dict[str, list[float]]] = {}
            for run in range(args.runs):
                for side, tree in (("base", base_tree), ("work tree", REPO)):
                    summary = run_side(tree, args.script, extra)
                    for preset, stats in summary["presets"].items():
                        per_side = medians.setdefault(preset, {"base": [], "work tree": []})
                        per_side[side].append(stats["median_plan_s"])
                    print(f"run {run + 1} {side} done", file=sys.stderr)
        finally:
            subprocess.run(
                ["git", "worktree", "remove", "--force", str(base_tree)], cwd=REPO, check=False
            )
    print(f"median plan time per run (s), {args.base} → work tree:")
    for preset, per_side in medians.items():
        base = ", ".join(f"{t:.3f}" for t in per_side["base"])
        work = ", ".join(f"{t:.3f}" for t in per_side["work tree"])
        print(f"  {preset:22s} {base}  →  {work}")


if __name__ == "__main__":
    main()
