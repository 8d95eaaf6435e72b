"""Virtual-cell speed: simulated seconds per wall second, and lifts per second in a batch.

    python benchmarks/cell.py [--lifts 24] [--record FILE]

Prints one line per figure and a JSON summary as the last line (``--record`` also writes it, with
the command, machine and load: ``benchmarks/record.py``). Runs on one core (the cell is
single-threaded); numbers depend on the machine's load: the per-CPU-second figures much less.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np
import record

from gompst.cell.calibration import static_hold
from gompst.cell.lift import LiftRequest, LiftRunner
from gompst.config import REPO_ROOT, load_params
from gompst.robot.model import load_robot_from_params


def summarise(single: dict, batch: dict) -> dict:
    """The JSON summary from the single lift's (best of its repeats) and the batch's figures:
    ``single`` holds ``request``, ``sim_s``, ``hold_s``, ``wall_s``, ``cpu_s``;
    ``batch`` ``lifts``, ``failed``, ``sim_s``, ``wall_s``, ``cpu_s``, ``masses_kg``, the
    ``angles_deg``, and the ``a_max`` / ``j_max`` ranges."""
    return {
        "lift": {
            **single,
            "real_time_factor": single["sim_s"] / single["wall_s"],
            "real_time_factor_per_cpu_s": single["sim_s"] / single["cpu_s"],
        },
        "batch": {
            **batch,
            "lifts_per_s_wall": batch["lifts"] / batch["wall_s"],
            "lifts_per_cpu_s": batch["lifts"] / batch["cpu_s"],
        },
    }


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lifts", type=int, default=24)
    record.add_record_argument(ap, "cell")
    return ap


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    run = record.start()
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
    single = {
        "request": dataclasses.asdict(req),
        "hold_s": float(runner.cell.lift.hold_s),
        "repeats": 3,
        "sim_s": sim_s,
        "timestep_s": float(runner.cell.timestep_s),
        "wall_s": best,
        "cpu_s": best_cpu,
    }
    print(
        f"one lift: {sim_s:.2f} s simulated in {best:.3f} s wall ({best_cpu:.3f} s CPU) -> "
        f"{sim_s / best:.1f}x real time wall, {sim_s / best_cpu:.1f}x per CPU second"
    )

    rng = np.random.default_rng(0)
    masses = [float(m) for m in params.object.train_masses_kg]
    angles, j_maxes, a_range = [0.0, 30.0, 45.0, 60.0, 90.0], [50.0, 150.0, 500.0, 2000.0], (3, 30)
    requests = [
        LiftRequest(
            float(rng.choice(masses)),
            float(rng.choice(angles)),
            float(rng.uniform(*a_range)),
            float(rng.choice(j_maxes)),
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
    batch = {
        "lifts": len(requests),
        "failed": int(failed),
        "sim_s": sim_total,
        "wall_s": wall,
        "cpu_s": cpu,
        "masses_kg": masses,
        "angles_deg": angles,
        "a_max_range": list(a_range),
        "j_max_values": j_maxes,
    }
    print(
        f"batch: {len(requests)} lifts ({failed} failed, {sim_total:.1f} s simulated) in "
        f"{wall:.2f} s wall ({cpu:.2f} s CPU) -> {len(requests) / wall:.2f} lifts/s wall, "
        f"{len(requests) / cpu:.2f} lifts per CPU second"
    )
    print(json.dumps(record.write_record(args.record, summarise(single, batch), run)))


if __name__ == "__main__":
    main()
