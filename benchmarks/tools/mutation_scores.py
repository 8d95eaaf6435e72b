"""Mutation score per core module from the last `mutmut run` (``make mutation``).

    python benchmarks/tools/mutation_scores.py [--equivalent docs/mutation-equivalent.txt]
        [--markdown docs/mutation-scores.md] [--results FILE]

Reads ``mutmut results --all true`` (or a saved copy of its output, ``--results``) and prints,
per module of ``[tool.mutmut] only_mutate``: mutants, killed, survived (timeouts count as
killed: the test run did not pass), those declared equivalent in the equivalent-mutants file (a
name and the reason per line: ``gompst.data.augment.x_augment__mutmut_47  concat index reset
again at the end``), those not reached by any selected test, those not run yet, and the score
= killed / (killed + survived + no tests − equivalent) — a mutant no selected test reaches is
not killed — shown only for a module whose every mutant was run. Surviving or unreached mutants
that are not declared equivalent are listed: each is a test to write. ``--markdown`` also
writes that as a page (the table, the open survivors, the declared equivalents with their
reasons), replacing the file atomically.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

KILLED = {"killed", "timeout", "segfault", "suspicious"}
LINE = re.compile(r"^\s*(?P<name>[\w.ǁ]+__mutmut_\d+): (?P<status>.+?)\s*$")
COLUMNS = ("mutants", "killed", "survived", "equivalent", "no tests", "not run")


def module_of(name: str) -> str:
    """``gompst.data.augment.x_augment__mutmut_3`` → ``gompst.data.augment``."""
    head = name.rsplit("__mutmut_", 1)[0]
    parts = head.split(".")
    return ".".join(p for p in parts if not p.startswith("x_") and not p.startswith("xǁ"))


def read_equivalent(path: Path) -> dict[str, str]:
    """``{mutant name: reason}`` of the equivalent-mutants file (``#`` lines are comments).
    Raises ``ValueError`` naming the line of an entry without a reason."""
    if not path.is_file():
        return {}
    out = {}
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if line.strip() and not line.startswith("#"):
            name, _, reason = line.strip().partition(" ")
            if not reason.strip():
                raise ValueError(f"{path}:{number}: '{name}' has no reason")
            out[name] = reason.strip()
    return out


@dataclass
class Tally:
    """Counts per module (keys of :data:`COLUMNS`), the surviving or unreached mutants not
    declared equivalent, and the declared equivalents among them (name → reason)."""

    counts: dict[str, dict[str, int]] = field(default_factory=dict)
    open_survivors: list[str] = field(default_factory=list)
    equivalent_used: dict[str, str] = field(default_factory=dict)

    def score(self, module: str) -> float | None:
        """Killed share of the non-equivalent mutants, in %, or None while some are not run."""
        c = self.counts[module]
        tested = c["killed"] + c["survived"] + c["no tests"] - c["equivalent"]
        if not tested or c["not run"]:
            return None
        return 100.0 * c["killed"] / tested


def tally(results_text: str, equivalent: dict[str, str]) -> Tally:
    """Tally ``mutmut results --all true`` output against the declared equivalents."""
    out = Tally()
    counts: dict[str, dict[str, int]] = defaultdict(lambda: dict.fromkeys(COLUMNS, 0))
    for line in results_text.splitlines():
        m = LINE.match(line)
        if m is None:
            continue
        name, status = m["name"], m["status"]
        module = counts[module_of(name)]
        module["mutants"] += 1
        if status in KILLED:
            module["killed"] += 1
        elif status in ("survived", "no tests"):
            module[status] += 1
            if name in equivalent:
                module["equivalent"] += 1
                out.equivalent_used[name] = equivalent[name]
            else:
                out.open_survivors.append(name)
        else:
            module["not run"] += 1
    out.counts = dict(counts)
    return out


def _score_text(t: Tally, module: str) -> str:
    score = t.score(module)
    return "n/a" if score is None else f"{score:.1f} %"


def markdown(t: Tally, command: str) -> str:
    """The page ``--markdown`` writes."""
    when = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# Mutation scores (generated)",
        "",
        f"Written by `{command}` on {when} from the mutants of the last `mutmut run`s; do not",
        "edit by hand (docs/testing.md says how the runs are made and what the scores mean).",
        "Score = killed / (killed + survived + no tests − equivalent); timeouts count as killed.",
        "",
        "| module | " + " | ".join(COLUMNS) + " | score |",
        "|---|" + "---|" * (len(COLUMNS) + 1),
    ]
    for module in sorted(t.counts):
        c = t.counts[module]
        cells = " | ".join(str(c[k]) for k in COLUMNS)
        lines.append(f"| `{module}` | {cells} | **{_score_text(t, module)}** |")
    lines += [
        "",
        f"## Surviving or unreached mutants not declared equivalent ({len(t.open_survivors)})",
        "",
    ]
    lines += [f"- `{name}`" for name in t.open_survivors] or ["None."]
    lines += [
        "",
        f"## Survivors declared equivalent or accepted ({len(t.equivalent_used)})",
        "",
        "From docs/mutation-equivalent.txt; `mutmut show NAME` shows each mutant.",
        "",
        "| mutant | why |",
        "|---|---|",
    ]
    lines += [f"| `{name}` | {reason} |" for name, reason in sorted(t.equivalent_used.items())]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--equivalent", type=Path, default=Path("docs/mutation-equivalent.txt"))
    parser.add_argument("--markdown", type=Path, default=None, help="also write this page")
    parser.add_argument(
        "--results", type=Path, default=None, help="saved `mutmut results --all true` output"
    )
    args = parser.parse_args(argv)
    if args.results is not None:
        text = args.results.read_text(encoding="utf-8")
    else:
        mutmut = Path(sys.executable).with_name("mutmut")
        text = subprocess.run(
            [str(mutmut), "results", "--all", "true"], capture_output=True, text=True, check=True
        ).stdout
    t = tally(text, read_equivalent(args.equivalent))
    print(f"{'module':<38}" + "".join(f"{c:>11}" for c in COLUMNS) + f"{'score':>8}")
    for name in sorted(t.counts):
        c = t.counts[name]
        print(
            f"{name:<38}" + "".join(f"{c[k]:>11}" for k in COLUMNS) + f"{_score_text(t, name):>8}"
        )
    if t.open_survivors:
        print(f"\n{len(t.open_survivors)} surviving or unreached mutants not declared equivalent:")
        for name in t.open_survivors:
            print(f"  {name}")
    if args.markdown is not None:
        from gompst.io import atomic_path

        command = "python benchmarks/tools/mutation_scores.py --markdown " + str(args.markdown)
        with atomic_path(args.markdown) as tmp:
            Path(tmp).write_text(markdown(t, command), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
