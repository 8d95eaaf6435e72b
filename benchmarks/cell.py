"""Virtual-cell speed: simulated seconds per wall second, and lifts per second in a batch.

    python benchmarks/cell.py [--lifts 24]

Prints one line per figure and a JSON summary as the last line. Runs on one core (the cell is
single-threaded); numbers depend on the machine's load.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from gompst.cell.calibration import static_hold
from gompst.cell.lift import LiftRequest, LiftRunner
from gompst.config import REPO_ROOT, load_params
from gompst.robot.model import load_robot_from_params


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lifts", type=int, default=24)
    args = parser.parse_args()
    params = load_params(REPO_ROOT / "params.yaml")
    robot = load_robot_from_params(params)
    runner = LiftRunner.from_params(robot, params)
    for angle in (0.0, 30.0, 45.0, 60.0, 90.0):  # warm the IK-path and scene caches
        runner.joint_path(angle)
    runner.scene(1.5)
    static_hold(runner, 1.5, 0.0, 0.1)

    # a slow lift whose run (settle + motion + hold) lasts about 2 s of simulated time
    req = LiftRequest(1.5, 0.0, 1.2, 12.0, seed=0)
    best, best_cpu = np.inf, np.inf
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        res = runner.run(req, keep_record=True)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    sim_s = float(res.record.truth_t[-1] + runner.cell.timestep_s)
    rt, rt_cpu = sim_s / best, sim_s / best_cpu
    print(
        f"one lift: {sim_s:.2f} s simulated in {best:.3f} s wall ({best_cpu:.3f} s CPU) -> "
        f"{rt:.1f}x real time wall, {rt_cpu:.1f}x per CPU second"
    )

    rng = np.random.default_rng(0)
    masses = [float(m) for m in params.object.train_masses_kg]
    requests = [
        LiftRequest(
            float(rng.choice(masses)),
            float(rng.choice([0.0, 30.0, 45.0, 60.0, 90.0])),
            float(rng.uniform(3.0, 30.0)),
            float(rng.choice([50.0, 150.0, 500.0, 2000.0])),
            seed=k,
        )
        for k in range(args.lifts)
    ]
    t0, c0 = time.perf_counter(), time.process_time()
    sim_total = 0.0
    failed = 0
    for r in requests:
        out = runner.run(r, keep_record=True)
        sim_total += float(out.record.truth_t[-1])
        failed += out.failed
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rate, rate_cpu = len(requests) / wall, len(requests) / cpu
    print(
        f"batch: {len(requests)} lifts ({failed} failed, {sim_total:.1f} s simulated) in "
        f"{wall:.2f} s wall ({cpu:.2f} s CPU) -> {rate:.2f} lifts/s wall, "
        f"{rate_cpu:.2f} lifts per CPU second"
    )
    print(
        json.dumps(
            {
                "lift_sim_s": round(sim_s, 3),
                "lift_wall_s": round(best, 4),
                "real_time_factor": round(rt, 2),
                "real_time_factor_per_cpu_s": round(rt_cpu, 2),
                "batch_lifts": len(requests),
                "batch_wall_s": round(wall, 3),
                "lifts_per_s_wall": round(rate, 3),
                "lifts_per_cpu_s": round(rate_cpu, 3),
            }
        )
    )


if __name__ == "__main__":
    main()
