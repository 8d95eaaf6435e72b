"""How much the CPU's math kernels change the virtual cell's raw logs.

    python benchmarks/tools/cpu_kernels.py [--lifts 12] [--regime paper]

Two machines of "the same type" may still pick different code paths for the same floating-point
operation: glibc's libm chooses FMA/AVX2 variants of exp, log, sin, cos, pow at load time, numpy
dispatches its ufunc loops to the widest SIMD extension the CPU has (AVX2 here, AVX-512 where
present), torch's ATen picks AVX2 or AVX-512 kernels. Results then differ in the last bits. This
tool runs the same seeded lifts (``gompst lift``) in fresh processes, once as the machine chooses
and once per emulated narrower CPU (the same switches the libraries document:
``GLIBC_TUNABLES=glibc.cpu.hwcaps=-…``, ``NPY_DISABLE_CPU_FEATURES``, ``ATEN_CPU_CAPABILITY``),
and prints per variant how many raw-log files differ, the largest relative difference of a logged
number, and whether any lift's outcome (held / failed, failure time) changed.
It cannot emulate a wider CPU than this one (e.g. AVX-512 on an AVX2 machine).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

VARIANTS: dict[str, dict[str, str]] = {
    "machine's choice": {},
    "libm without FMA/AVX2": {
        "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2_Usable,-FMA_Usable,-AVX_Usable,-AVX2,-FMA,-AVX"
    },
    "numpy without AVX2/FMA": {"NPY_DISABLE_CPU_FEATURES": "AVX2 FMA3 F16C AVX"},
    "torch default kernels": {"ATEN_CPU_CAPABILITY": "default"},
}


def lifts(n: int, rng: np.random.Generator) -> list[dict[str, float | int]]:
    """``n`` seeded lifts spread over the collection's range (masses, angles, limits)."""
    return [
        {
            "mass": float(rng.choice([1.3, 1.5, 1.7, 2.0])),
            "angle": float(rng.choice([0.0, 45.0, 90.0])),
            "a_max": round(float(rng.uniform(4.0, 30.0)), 3),
            "j_max": round(float(rng.uniform(40.0, 800.0)), 2),
            "seed": int(rng.integers(0, 2**31)),
        }
        for _ in range(n)
    ]


def run_lifts(cases, env_extra: dict[str, str], out: Path, regime: str) -> list[dict]:
    env = {**os.environ, **env_extra}
    results = []
    gompst = Path(sys.executable).with_name("gompst")
    for case in cases:
        cmd = [str(gompst), "lift", "--regime", regime, "--log-dir", str(out)]
        cmd += ["--mass", str(case["mass"]), "--angle-deg", str(case["angle"])]
        cmd += ["--a-max", str(case["a_max"]), "--j-max", str(case["j_max"])]
        cmd += ["--seed", str(case["seed"])]
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        results.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return results


def _numbers(path: Path) -> np.ndarray:
    return np.atleast_2d(np.genfromtxt(path, delimiter=",", skip_header=1))


def compare(a: Path, b: Path) -> tuple[int, int, float]:
    """(files, differing files, largest difference of a logged number in the CSVs relative to
    the largest magnitude of its column, so that a value crossing zero does not count as 100 %)."""
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    differing, worst = 0, 0.0
    for rel in files:
        if (a / rel).read_bytes() == (b / rel).read_bytes():
            continue
        differing += 1
        if rel.suffix == ".csv":
            x, y = _numbers(a / rel), _numbers(b / rel)
            scale = np.maximum(np.nanmax(np.abs(x), axis=0), 1e-300)
            worst = max(worst, float(np.nanmax(np.abs(x - y) / scale)))
    return len(files), differing, worst


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lifts", type=int, default=12)
    parser.add_argument("--regime", default="paper")
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args(argv)
    cases = lifts(args.lifts, np.random.default_rng(args.seed))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        outcomes = {}
        for i, (name, env) in enumerate(VARIANTS.items()):
            outcomes[name] = run_lifts(cases, env, root / str(i), args.regime)
        reference = next(iter(VARIANTS))
        print(f"{len(cases)} lifts, regime {args.regime}; reference: the {reference}")
        print(f"{'variant':<26} {'files differing':>16} {'max diff/scale':>14} {'outcomes':>9}")
        for i, name in enumerate(VARIANTS):
            n, differing, worst = compare(root / "0", root / str(i))
            same = sum(
                (a["failed"], a["t_fail_s"]) == (b["failed"], b["t_fail_s"])
                for a, b in zip(outcomes[reference], outcomes[name], strict=True)
            )
            print(f"{name:<26} {differing:>7} of {n:<6} {worst:>14.2e} {same:>4}/{len(cases)}")


if __name__ == "__main__":
    main()
