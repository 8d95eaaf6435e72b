"""Benchmark: the wall time of a fresh ``gompst plan`` process and of ``gompst plan --server``.

Prints, for J-GOMP and GOMP-ST on one problem (default the paper's 0.9 m transport):

1. the wall time of a fresh ``python -m gompst plan`` process, median (min–max) over ``--runs``
   runs, beside a bare interpreter start (``python -c pass``);
2. the import-time breakdown of one such process (``-X importtime``): the modules with the
   largest cumulative import time, top level and one level down;
3. the first-plan breakdown of one fresh process: imports, params and robot, problem, planner
   stack, torch and the model file (GOMP-ST), the plan itself (QP compilation, linearisation,
   QP solves, the rest), writing the ``.npz``;
4. ``gompst plan --server`` against a ``gompst serve`` this script starts: the wall time of the
   first request per preset and the median over ``--runs`` requests after it (each a fresh
   client process), and the service's own compute time.

GOMP-ST uses ``--model`` if given, else the trained ``data/paper/models/h6/model.pt`` when it
exists, else the synthetic shear network of ``benchmarks/planner.py``. The machine's load
average is printed before and after (a concurrent job inflates every figure). Last stdout line:
the JSON summary.

``--warm-start FILE`` starts the service with the learned warm start (docs/warm-start.md), so
its GOMP-ST requests are warm-started; ``--record FILE`` also writes the JSON summary there
with the command, machine and load (``benchmarks/record.py``; ``results/benchmarks/…``, which
benchmarks/README.md quotes).

    .venv/bin/python benchmarks/cold_start.py [--runs 5] [--problem FILE] [--model FILE]
        [--warm-start FILE] [--record FILE]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import record

from gompst.config import REPO_ROOT

PROBLEM = REPO_ROOT / "conf" / "problem" / "files" / "transport_0.9m.yaml"
TRAINED = REPO_ROOT / "data" / "paper" / "models" / "h6" / "model.pt"
MASS_KG = "1.5"

#: One fresh process, timed phase by phase (argv: preset, problem, model or "", out).
PHASES = r"""
import time
t0 = time.perf_counter()
phases = {}
def mark(name):
    global t0
    now = time.perf_counter()
    phases[name] = now - t0
    t0 = now
import json, sys
from pathlib import Path
from gompst.cli import build_parser, load_problem_or_bad_input
from gompst.planner import commands
mark("import gompst.cli")
build_parser()
mark("build the parser (subcommands)")
from gompst.planner import PlanRequest, plan
import gompst.planner.session
mark("import the planner (cvxpy, clarabel, pinocchio, coal)")
import gompst.config
mark("import the config (omegaconf)")
res = commands.PlanResources.load(None)
mark("params + robot (PlanResources.load)")
preset, problem_file, model, out = sys.argv[1:5]
problem = load_problem_or_bad_input(problem_file)
mark("problem file")
if model:
    import torch
    mark("import torch")
    res.models.learned(Path(model))
    mark("load the model file")
request = PlanRequest(problem, preset, res.default_mass_kg, model or None, None,
                      res.settings.t_step_s)
t_plan = time.perf_counter()
result = plan(request, res.robot, res.settings, cache=res.qp_cache, models=res.models)
mark("plan")
result.trajectory.save(out)
mark("write the .npz")
print(json.dumps({"phases": phases, "timings": result.timings,
                  "compute_time_s": result.compute_time_s, "feasible": result.feasible}))
"""


def _median(values: list[float]) -> float:
    return float(statistics.median(values))


def _timed(cmd: list[str], **kw) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, cwd=REPO_ROOT, **kw)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr[-2000:]}")
    return wall, proc


def plan_argv(preset: str, problem: Path, model: Path, out: Path) -> list[str]:
    argv = ["plan", "--problem", str(problem), "--planner", preset, "--out", str(out)]
    if preset == "gompst":
        argv += ["--model", str(model), "--mass", MASS_KG]
    return argv


def import_breakdown(stderr: str, top: int = 12) -> list[dict]:
    """The ``top`` modules of largest cumulative import time, at depth 0 and 1."""
    rows = []
    for line in stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        _, cumulative, name = line[len("import time:") :].split("|")
        depth = (len(name) - len(name.lstrip())) // 2
        if depth <= 1:
            rows.append({"module": name.strip(), "depth": depth, "ms": int(cumulative) / 1e3})
    rows.sort(key=lambda r: -r["ms"])
    return rows[:top]


def synthetic_model(directory: Path) -> Path:
    spec = importlib.util.spec_from_file_location(
        "bench_planner", REPO_ROOT / "benchmarks" / "planner.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.synthetic_shear_model(directory / "h6" / "model.pt")


class Service:
    """``gompst serve --port 0`` in a subprocess."""

    def __init__(self, warm_start: Path | None = None) -> None:
        extra = [] if warm_start is None else ["--warm-start", str(warm_start)]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "gompst", "serve", "--port", "0", *extra],
            cwd=REPO_ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        line: list[str] = []
        reader = threading.Thread(target=lambda: line.append(self.proc.stdout.readline()))
        reader.start()
        reader.join(300)
        if not line or not line[0].strip():
            self.proc.kill()
            raise RuntimeError("gompst serve did not start")
        self.url = json.loads(line[0])["url"]

    def stop(self) -> dict:
        request = urllib.request.Request(self.url + "/health")
        with urllib.request.urlopen(request, timeout=60) as resp:
            health = json.loads(resp.read())
        request = urllib.request.Request(self.url + "/shutdown", data=b"", method="POST")
        urllib.request.urlopen(request, timeout=60).close()
        self.proc.communicate(timeout=120)
        return health


PRESETS = ("jgomp", "gompst")


def summarise(m: dict) -> dict:
    """The JSON summary from the measurements ``m``: ``problem``, ``bare`` (interpreter start
    walls), per preset ``fresh`` walls, ``imports`` rows, ``first_plan`` report and ``server``
    (``first`` wall, ``walls``, ``computes``), the service's ``health`` and ``warm_start``."""
    out: dict = {"python_start_s": _median(m["bare"]), "problem": m["problem"], "runs": m["runs"]}
    for preset in PRESETS:
        out[f"fresh_{preset}_s"] = _median(m["fresh"][preset])
        out[f"imports_{preset}"] = m["imports"][preset]
        out[f"first_plan_{preset}"] = m["first_plan"][preset]
        server = m["server"][preset]
        out[f"server_{preset}_first_s"] = server["first"]
        out[f"server_{preset}_s"] = _median(server["walls"])
        out[f"server_{preset}_compute_s"] = _median(server["computes"])
    out["service_warm_start"] = m["warm_start"]
    out["service"] = {k: m["health"][k] for k in ("served", "errors", "qps_compiled")}
    out["gompst_model"] = m["model"]
    return out


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--problem", type=Path, default=PROBLEM)
    ap.add_argument("--model", type=Path, default=None)
    ap.add_argument("--warm-start", type=Path, default=None, help="the service's warm start")
    record.add_record_argument(ap, "cold_start")
    return ap


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    run = record.start()
    tmp = Path(tempfile.mkdtemp(prefix="gompst-cold-"))
    if args.model is not None:
        model, model_label = args.model.resolve(), str(args.model)
    elif TRAINED.is_file():
        model, model_label = TRAINED, str(TRAINED.relative_to(REPO_ROOT))
    else:
        model, model_label = synthetic_model(tmp), "synthetic shear network (h=6)"
    python = [sys.executable]
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"
    )
    print(f"load average before: {run.load_before[0]:.2f} (1 min)")
    print(f"problem: {args.problem.name}; GOMP-ST model: {model_label}; runs: {args.runs}")
    m: dict = {"problem": args.problem.name, "runs": args.runs, "model": model_label}
    m["bare"] = bare = [_timed([*python, "-c", "pass"])[0] for _ in range(args.runs)]
    print(f"\nbare interpreter start (python -c pass): median {_median(bare):.3f} s")

    print("\n1. fresh `python -m gompst plan` process, wall time")
    m["fresh"] = {}
    for preset in PRESETS:
        out = tmp / f"{preset}.npz"
        m["fresh"][preset] = walls = [
            _timed([*python, "-m", "gompst", *plan_argv(preset, args.problem, model, out)])[0]
            for _ in range(args.runs)
        ]
        print(
            f"  {preset:7s} median {_median(walls):.3f} s "
            f"(min {min(walls):.3f}, max {max(walls):.3f})"
        )

    print("\n2. import time of one fresh process (-X importtime, cumulative ms)")
    m["imports"] = {}
    for preset in PRESETS:
        argv = plan_argv(preset, args.problem, model, tmp / f"{preset}-imp.npz")
        _, proc = _timed([*python, "-X", "importtime", "-m", "gompst", *argv])
        m["imports"][preset] = rows = import_breakdown(proc.stderr)
        print(f"  {preset}:")
        for row in rows:
            print(f"    {row['ms']:8.1f} ms  {'  ' * row['depth']}{row['module']}")

    print("\n3. first plan of one fresh process, phase by phase (s)")
    m["first_plan"] = {}
    for preset in PRESETS:
        extra = str(model) if preset == "gompst" else ""
        out = str(tmp / f"{preset}-phases.npz")
        _, proc = _timed([*python, "-c", PHASES, preset, str(args.problem), extra, out])
        m["first_plan"][preset] = report = json.loads(proc.stdout.strip().splitlines()[-1])
        print(f"  {preset}:")
        for name, seconds in report["phases"].items():
            print(f"    {seconds:7.3f}  {name}")
        t = report["timings"]
        # compile_s overlaps qp_s: the Clarabel set-up of a new QP runs in its first solve
        print(
            f"            of the plan ({report['compute_time_s']:.3f}): QP compilation "
            f"{t['compile_s']:.3f}, linearisation {t['linearise_s']:.3f}, QP solves "
            f"{t['qp_s']:.3f} (incl. Clarabel set-up)"
        )

    print("\n4. `gompst plan --server` (a fresh client process per request)")
    service = Service(args.warm_start)
    m["warm_start"] = None if args.warm_start is None else str(args.warm_start)
    m["server"] = {}
    for preset in PRESETS:
        cmd = [*python, "-m", "gompst", *plan_argv(preset, args.problem, model, tmp / "s.npz")]
        cmd += ["--server", service.url]
        first, proc = _timed(cmd)
        walls, computes = [], []
        for _ in range(args.runs):
            wall, proc = _timed(cmd)
            walls.append(wall)
            computes.append(json.loads(proc.stdout.strip().splitlines()[-1])["compute_time_s"])
        m["server"][preset] = {"first": first, "walls": walls, "computes": computes}
        print(
            f"  {preset:7s} first {first:.3f} s; after it median {_median(walls):.3f} s wall "
            f"(min {min(walls):.3f}), of which the service's plan {_median(computes):.3f} s"
        )
    m["health"] = service.stop()
    out = record.write_record(args.record, summarise(m), run)
    print(f"\nload average after: {out['load_average']['after'][0]:.2f} (1 min)")
    print(json.dumps(out, sort_keys=True))


if __name__ == "__main__":
    main()
