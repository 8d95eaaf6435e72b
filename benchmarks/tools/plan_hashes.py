"""Fingerprints of the Table-1 plans: one hash per case, to show that a refactoring left them
bit-identical.

Plans every Table-1 case of ``gompst.experiments.cases.build_cases`` (the ``plan`` stage's
workload, sequentially, one shared QP cache) and prints one line per case: the case id, the
SHA-256 of its trajectory arrays (``q``, ``qd``, ``qdd`` as float64 bytes, ``t_step_s``), the
status, the horizon, the motion time, the QP solves and the SQP iterations; the last line is the
hash over all cases. Compute times are not hashed (they vary from run to run). Run it once on the
base commit and once on the change, and compare the outputs with ``diff``:

    .venv/bin/python benchmarks/tools/plan_hashes.py --data /path/to/data > after.txt
    PYTHONPATH=/path/to/base/src .venv/bin/python benchmarks/tools/plan_hashes.py \
        --data /path/to/data > before.txt

``--data DIR``: a pipeline's ``data/`` directory (read only) holding ``models/h{h}/model.pt``
and ``models/analytic/analytic.json``; without it, ``paths.models`` / ``paths.analytic`` of the
params file are used. Not one of ``make bench``'s scripts (it lives below ``benchmarks/``).
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from gompst.config import REPO_ROOT, load_params
from gompst.experiments.cases import build_cases, model_path, problem_path
from gompst.planner.qp import QPCache
from gompst.robot.model import load_robot_from_params

try:  # the same script runs on commits before and after the planner's public API moved
    from gompst.config import settings
    from gompst.planner import PlannerSettings, PlanRequest, plan
    from gompst.problem import load_problem

    def planner_config(params):
        return settings(params, "planner", PlannerSettings)

except ImportError:  # before: plan(request, robot, params)
    from gompst.experiments.problems import load_problem
    from gompst.planner.plan import PlanRequest, plan

    def planner_config(params):
        return params


def plan_fingerprint(result) -> str:
    """SHA-256 of a plan's trajectory arrays (``None``-safe: an infeasible plan hashes its
    status and reason)."""
    digest = hashlib.sha256()
    traj = result.trajectory
    if traj is None:
        digest.update(f"{result.status.value}|{result.reason}".encode())
    else:
        digest.update(repr(float(traj.t_step_s)).encode())
        for array in (traj.q, traj.qd, traj.qdd):
            digest.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
    return digest.hexdigest()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", type=Path, default=REPO_ROOT / "params.yaml")
    ap.add_argument("--data", type=Path, default=None, help="a pipeline's data/ (read only)")
    args = ap.parse_args()
    params = load_params(args.params)
    if args.data is not None:
        params = OmegaConf.merge(
            params,
            {
                "paths": {
                    "models": str(args.data / "models"),
                    "analytic": str(args.data / "models" / "analytic"),
                }
            },
        )
    experiment = build_cases(params)
    cases = experiment.table_plans
    missing = sorted(
        {str(p) for c in cases if (p := model_path(params, c.variant)) and not p.is_file()}
    )
    if missing:
        sys.exit(f"model files not found: {missing}")
    robot = load_robot_from_params(params)
    config = planner_config(params)
    problems = {c.problem: load_problem(problem_path(params, c.problem)) for c in cases}
    cache = QPCache(max_entries=64)
    total = hashlib.sha256()
    for case in cases:
        request = PlanRequest(
            problems[case.problem],
            case.variant.method,
            # as the plan stage: a mass-independent preset plans with the heaviest block
            mass_kg=case.mass_kg if case.mass_kg is not None else max(experiment.masses_kg),
            model_path=model_path(params, case.variant),
            d_safe=case.variant.d_safe,
            t_step_s=float(params.planner.t_step_s),
        )
        result = plan(request, robot, config, cache=cache)
        fingerprint = plan_fingerprint(result)
        line = (
            f"{case.plan_id} {fingerprint} {result.status.value} H={result.horizon} "
            f"T={result.motion_time_s!r} qp={result.qp_solves} it={result.iterations}"
        )
        print(line, flush=True)
        total.update(line.encode())
    print(f"all {len(cases)} {total.hexdigest()}")


if __name__ == "__main__":
    main()
