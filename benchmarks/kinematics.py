"""Timing of the robot-model layer (medians over repeats, one process, one thread).

``python benchmarks/kinematics.py [--repeats 50]`` prints JSON with the median wall time of

- specific force + Jacobian for 100 waypoints (goal ≤ 2 ms);
- all collision distances + gradients for 100 waypoints of the 0.9 m transport problem with the
  1.5 kg block held, default broad phase (goal ≤ 10 ms), and with every pair exact;
- one IK solve from a near seed (the cell's 125 Hz use; goal ≤ ~2 ms) and from ``home_q``.

The waypoints are the straight joint-space line from start to goal plus seeded noise.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
from omegaconf import OmegaConf

from gompst.config import REPO_ROOT, compose_params
from gompst.problem import load_problem_set
from gompst.robot.ik import solve_ik
from gompst.robot.model import load_robot_from_params
from gompst.robot.specific_force import specific_force_jacobian


def _median_ms(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e3)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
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

    results = {
        "machine": f"{platform.processor() or platform.machine()}, "
        f"{platform.python_implementation()} {platform.python_version()}"
    }
    results["specific_force_jacobian_100_ms"] = _median_ms(
        lambda: specific_force_jacobian(robot, q, qd, qdd, data), args.repeats
    )
    fast = problem.collision_model(robot, 1.5)
    exact = problem.collision_model(robot, 1.5, broad_phase_m=np.inf)
    results["collision_pairs"] = fast.n_pairs
    d_fast = fast.distances_batch(q)
    results["collision_exact_fraction_default"] = float(np.mean(d_fast <= fast.broad_phase_m))
    results["collision_distances_gradients_100_ms"] = _median_ms(
        lambda: fast.distances_and_gradients_batch(q), args.repeats
    )
    results["collision_distances_gradients_100_all_exact_ms"] = _median_ms(
        lambda: exact.distances_and_gradients_batch(q), args.repeats
    )
    results["collision_distances_100_ms"] = _median_ms(
        lambda: fast.distances_batch(q), args.repeats
    )
    targets = [robot.tool_pose(qk, data) for qk in q]
    seeds = q + rng.normal(0.0, 0.01, q.shape)  # one 8 ms control step of motion, roughly
    k = iter(range(10**9))

    def near():
        i = next(k) % len(q)
        solve_ik(robot, targets[i], seeds[i], free_axis_rotation=True, data=data)

    results["ik_near_seed_ms"] = _median_ms(near, max(args.repeats, 200))

    def far():
        i = next(k) % len(q)
        solve_ik(robot, targets[i], robot.home_q, free_axis_rotation=True, data=data)

    results["ik_from_home_ms"] = _median_ms(far, max(args.repeats, 100))
    print(
        json.dumps(
            {k_: round(v, 3) if isinstance(v, float) else v for k_, v in results.items()}, indent=1
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
