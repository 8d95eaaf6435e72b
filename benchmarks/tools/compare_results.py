"""Compare the working tree's ``results/`` with a commit's, measured times aside (issue 22).

    python benchmarks/tools/compare_results.py [--rev HEAD] [--root results]

Every file under ``--root`` that the commit holds is compared with the working tree's copy:
byte for byte, and where the bytes differ, again with the measured times masked — JSON keys and
CSV columns whose name says they are a measured time (``wall``, ``compute_time``, ``_s`` of a
stage time, ``lifts_per_s``, ``timings``…; :data:`TIME_NAME`) are dropped before comparing, and
Markdown/LaTeX lines of a compute-time table block are compared as lines. Prints one line per
file that is not identical (``times only`` or ``DIFFERS`` with the first differing entry) and a
summary; exit 0 when every file is identical or differs in measured times only.
"""

from __future__ import annotations

import argparse
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd

#: A key or column that holds a measured time or rate (never a result).
TIME_NAME = re.compile(
    r"(wall|compute_time|compute_s|elapsed|lifts_per_s|timings|stage_times|_time_s$|^time_s$|"
    r"median_compute|median_plan|p90_plan|max_plan|linearise_s|qp_s|compile_s)",
    re.IGNORECASE,
)
#: Files that are measured times in full.
TIME_FILES = ("stage_times.json",)


def _git_show(rev: str, path: str) -> bytes | None:
    out = subprocess.run(["git", "show", f"{rev}:{path}"], capture_output=True, check=False)
    return out.stdout if out.returncode == 0 else None


def _strip_json(value):
    if isinstance(value, dict):
        return {k: _strip_json(v) for k, v in value.items() if not TIME_NAME.search(k)}
    if isinstance(value, list):
        return [_strip_json(v) for v in value]
    return value


def _first_difference(a, b, where: str = "") -> str:
    if type(a) is not type(b):
        return f"{where or '/'}: {a!r} != {b!r}"
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b), key=str):
            if k not in a or k not in b:
                return f"{where}/{k}: present in one only"
            if a[k] != b[k]:
                return _first_difference(a[k], b[k], f"{where}/{k}")
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{where}: {len(a)} != {len(b)} entries"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            if x != y:
                return _first_difference(x, y, f"{where}[{i}]")
    return f"{where or '/'}: {a!r} != {b!r}"


def compare(old: bytes, new: bytes, name: str) -> tuple[str, str]:
    """``("identical" | "times only" | "DIFFERS", detail)`` for one file's two versions."""
    if old == new:
        return "identical", ""
    if name.endswith(TIME_FILES):
        return "times only", "a file of measured times"
    if name.endswith(".json"):
        a, b = _strip_json(json.loads(old)), _strip_json(json.loads(new))
        return ("times only", "") if a == b else ("DIFFERS", _first_difference(a, b))
    if name.endswith(".csv"):
        a, b = pd.read_csv(io.BytesIO(old)), pd.read_csv(io.BytesIO(new))
        keep = [c for c in a.columns if not TIME_NAME.search(str(c))]
        if list(a.columns) != list(b.columns):
            return "DIFFERS", "columns differ"
        a, b = a[keep], b[keep]
        if a.shape == b.shape and a.equals(b):
            return "times only", ""
        if a.shape != b.shape:
            return "DIFFERS", f"shape {a.shape} != {b.shape}"
        rows = (a != b) & ~(a.isna() & b.isna())
        r, c = next(zip(*rows.to_numpy().nonzero(), strict=True))
        return "DIFFERS", f"row {r} column {keep[c]}: {a.iat[r, c]!r} != {b.iat[r, c]!r}"
    if name.endswith((".md", ".tex")):
        return _compare_tables(old.decode().splitlines(), new.decode().splitlines())
    return "DIFFERS", "binary content differs"


def _compare_tables(old: list[str], new: list[str]) -> tuple[str, str]:
    """Text tables (Table 1's .md / .tex): a differing line counts as a measured time when the
    block it stands in is headed by a "Compute time" row."""
    if len(old) != len(new):
        return "DIFFERS", f"{len(old)} != {len(new)} lines"
    block = ""
    differing = []
    for x, y in zip(old, new, strict=True):
        if "**" in x or "multicolumn" in x:
            block = x
        if x != y:
            differing.append((x, "Compute time" in block))
    if all(is_time for _, is_time in differing):
        return "times only", f"{len(differing)} compute-time rows"
    first = next(x for x, is_time in differing if not is_time)
    return "DIFFERS", f"{len(differing)} lines differ, first: {first[:80]!r}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="HEAD")
    ap.add_argument("--root", default="results")
    args = ap.parse_args()
    listed = subprocess.run(
        ["git", "ls-tree", "-r", "--name-only", args.rev, args.root],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    counts = {"identical": 0, "times only": 0, "DIFFERS": 0, "missing": 0}
    for name in listed:
        path = Path(name)
        if not path.exists():
            counts["missing"] += 1
            print(f"missing     {name}")
            continue
        old = _git_show(args.rev, name)
        verdict, detail = compare(old or b"", path.read_bytes(), name)
        counts[verdict] += 1
        if verdict != "identical":
            print(f"{verdict:11s} {name}  {detail}")
    print(json.dumps(counts))
    return 0 if counts["DIFFERS"] == 0 and counts["missing"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
