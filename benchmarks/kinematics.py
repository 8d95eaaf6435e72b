"""Timing of the robot-model layer (medians over repeats, one process, one thread).

``python benchmarks/kinematics.py [--repeats 50] [--record FILE]`` prints JSON with the median
wall time of

- specific force + Jacobian for 100 waypoints (goal ≤ 2 ms);
- all collision distances + gradients for 100 waypoints of the 0.9 m transport problem with the
  1.5 kg block held, default broad phase (goal ≤ 10 ms), and with every pair exact;
- one IK solve from a near seed (the cell's 125 Hz use; goal ≤ ~2 ms) and from ``home_q``.

The waypoints are the straight joint-space line from start to goal plus seeded noise.
``--record`` writes the summary with the command, machine and load (``benchmarks/record.py``).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import record
from omegaconf import OmegaConf

from gompst.config import REPO_ROOT, compose_params
from gompst.problem import load_problem_set
from gompst.robot.ik import solve_ik
from gompst.robot.model import load_robot_from_params
from gompst.robot.specific_force import specific_force_jacobian


def _samples(fn, repeats: int) -> list[float]:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


#: The timed quantities, in the order measured.
TIMED = (
    "specific_force_jacobian_100",
    "collision_distances_gradients_100",
    "collision_distances_gradients_100_all_exact",
    "collision_distances_100",
    "ik_near_seed",
    "ik_from_home",
)


def summarise(
    samples: dict[str, list[float]],
    *,
    waypoints: int,
    repeats: int,
    pairs: int,
    broad_phase_m: float,
    exact_fraction: float,
) -> dict:
    """The JSON summary: the set-up and, per quantity of :data:`TIMED`, the median of its
    ``samples`` (wall seconds of each repeat) in ms as ``<name>_ms``."""
    out: dict = {
        "waypoints": waypoints,
        "repeats": repeats,
        "collision_pairs": pairs,
        "broad_phase_m": broad_phase_m,
        "collision_exact_fraction_default": exact_fraction,
    }
    for name in TIMED:
        out[f"{name}_ms"] = float(np.median(samples[name]) * 1e3)
        out[f"{name}_repeats"] = len(samples[name])
    return out


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=50)
    record.add_record_argument(ap, "kinematics")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    run = record.start()
    params = OmegaConf.create(compose_params())
    robot = load_robot_from_params(params)
    problem = next(p for p in load_problem_set(params, REPO_ROOT) if p.name == "transport_0.9m")
    rng = np.random.default_rng(0)
    s = np.linspace(0.0, 1.0, 100)[:, None]
    q = problem.start_q + s * (problem.goal_q(robot) - problem.start_q)
    q = q + rng.normal(0.0, 0.05, q.shape)
    q[:, 1] -= 0.4 * np.sin(np.pi * s[:, 0])  # lift the arm over the wall
    qd = rng.uniform(-2.0, 2.0, q.shape)
    qdd = rng.uniform(-8.0, 8.0, q.shape)
    data = robot.new_data()

    samples: dict[str, list[float]] = {}
    samples["specific_force_jacobian_100"] = _samples(
        lambda: specific_force_jacobian(robot, q, qd, qdd, data), args.repeats
    )
    fast = problem.collision_model(robot, 1.5)
    exact = problem.collision_model(robot, 1.5, broad_phase_m=np.inf)
    d_fast = fast.distances_batch(q)
    facts = {
        "waypoints": len(q),
        "repeats": args.repeats,
        "pairs": fast.n_pairs,
        "broad_phase_m": float(fast.broad_phase_m),
        "exact_fraction": float(np.mean(d_fast <= fast.broad_phase_m)),
    }
    samples["collision_distances_gradients_100"] = _samples(
        lambda: fast.distances_and_gradients_batch(q), args.repeats
    )
    samples["collision_distances_gradients_100_all_exact"] = _samples(
        lambda: exact.distances_and_gradients_batch(q), args.repeats
    )
    samples["collision_distances_100"] = _samples(lambda: fast.distances_batch(q), args.repeats)
    targets = [robot.tool_pose(qk, data) for qk in q]
    seeds = q + rng.normal(0.0, 0.01, q.shape)  # one 8 ms control step of motion, roughly
    k = iter(range(10**9))

    def near():
        i = next(k) % len(q)
        solve_ik(robot, targets[i], seeds[i], free_axis_rotation=True, data=data)

    samples["ik_near_seed"] = _samples(near, max(args.repeats, 200))

    def far():
        i = next(k) % len(q)
        solve_ik(robot, targets[i], robot.home_q, free_axis_rotation=True, data=data)

    samples["ik_from_home"] = _samples(far, max(args.repeats, 100))
    results = record.write_record(args.record, summarise(samples, **facts), run)
    print(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
