"""Mutation score per core module from the last `mutmut run` (``make mutation``).

    python benchmarks/tools/mutation_scores.py [--equivalent docs/mutation-equivalent.txt]

Reads ``mutmut results --all true`` and prints, per module of ``[tool.mutmut] only_mutate``:
mutants, killed, survived (and timeouts, which count as killed: the test run did not pass),
those declared equivalent in the equivalent-mutants file (a name and the reason per line:
``gompst.data.augment.x_augment__mutmut_47  concat index reset again at the end``), those not
reached by any selected test, and the score = killed / (killed + survived − equivalent).
Surviving mutants that are not declared equivalent are listed: each is a test to write.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

KILLED = {"killed", "timeout", "segfault", "suspicious"}
LINE = re.compile(r"^\s*(?P<name>[\w.ǁ]+__mutmut_\d+): (?P<status>.+?)\s*$")


def module_of(name: str) -> str:
    """``gompst.data.augment.x_augment__mutmut_3`` → ``gompst.data.augment``."""
    head = name.rsplit("__mutmut_", 1)[0]
    parts = head.split(".")
    return ".".join(p for p in parts if not p.startswith("x_") and not p.startswith("xǁ"))


def read_equivalent(path: Path) -> dict[str, str]:
    if not path.is_file():
        return {}
    out = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, reason = line.strip().partition(" ")
            out[name] = reason.strip()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--equivalent", type=Path, default=Path("docs/mutation-equivalent.txt"))
    args = parser.parse_args(argv)
    mutmut = Path(sys.executable).with_name("mutmut")
    text = subprocess.run(
        [str(mutmut), "results", "--all", "true"], capture_output=True, text=True, check=True
    ).stdout
    equivalent = read_equivalent(args.equivalent)
    counts: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    open_survivors: list[str] = []
    for line in text.splitlines():
        m = LINE.match(line)
        if m is None:
            continue
        name, status = m["name"], m["status"]
        module = counts[module_of(name)]
        module["mutants"] += 1
        if status in KILLED:
            module["killed"] += 1
        elif status == "survived":
            module["survived"] += 1
            if name in equivalent:
                module["equivalent"] += 1
            else:
                open_survivors.append(name)
        elif status == "no tests":
            module["no tests"] += 1
        else:
            module["not run"] += 1
    cols = ("mutants", "killed", "survived", "equivalent", "no tests", "not run")
    print(f"{'module':<38}" + "".join(f"{c:>11}" for c in cols) + f"{'score':>8}")
    for name in sorted(counts):
        c = counts[name]
        tested = c["killed"] + c["survived"] - c["equivalent"]
        score = f"{100 * c['killed'] / tested:.1f} %" if tested and not c["not run"] else "n/a"
        print(f"{name:<38}" + "".join(f"{c[k]:>11}" for k in cols) + f"{score:>8}")
    if open_survivors:
        print(f"\n{len(open_survivors)} surviving mutants not declared equivalent:")
        for name in open_survivors:
            print(f"  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
