"""Benchmark: value + Jacobian of the suction constraints on a 100-waypoint trajectory.

Prints one JSON object: median / p90 wall time (ms) of ``evaluate`` for the learned constraint
(h = 1 and 6, hidden 64x64 and 128x128, float64 network), its parts (specific-force Jacobian,
network value + batched input gradient), and the analytic unimodal / multimodal constraints.
Goal (issue 5): learned h = 6 value + Jacobian ≤ 5 ms median. Run:

    .venv/bin/python benchmarks/learned_constraint.py [--repeats 200] [--threads 1] [--record FILE]

``--record`` also writes the JSON with the command, machine and load (``benchmarks/record.py``).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import record
import torch

from gompst.config import REPO_ROOT, load_params, settings
from gompst.constraints.analytic import MultimodalConstraint, UnimodalConstraint
from gompst.constraints.learned import LearnedSuctionConstraint
from gompst.constraints.multimodal_model import SuctionDatasheet, fit_multimodal
from gompst.learn.mlp import SuctionMLP
from gompst.learn.train import init_parameters
from gompst.robot.model import GripperSpec, ObjectSettings, load_robot_from_params
from gompst.robot.specific_force import specific_force_jacobian


def _samples(fn, repeats: int) -> list[float]:
    """Wall ms of ``repeats`` calls after 5 warm-up calls."""
    for _ in range(5):
        fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    return samples


def stats(samples_ms: list[float]) -> dict[str, float]:
    a = np.array(samples_ms)
    return {"median_ms": float(np.median(a)), "p90_ms": float(np.percentile(a, 90))}


#: The networks timed: (h, hidden sizes).
NETWORKS = tuple((h, hidden) for h in (1, 6) for hidden in ((64, 64), (128, 128)))


def network_key(h: int, hidden: tuple[int, ...]) -> str:
    return f"learned_h{h}_{'x'.join(map(str, hidden))}"


def summarise(facts: dict, samples: dict[str, list[float]]) -> dict:
    """The JSON summary: ``facts`` and the median / p90 of each timed call's samples (ms)."""
    return {**facts, **{name: stats(times) for name, times in samples.items()}}


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--waypoints", type=int, default=100)
    record.add_record_argument(ap, "learned_constraint")
    return ap


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    run = record.start()
    torch.set_num_threads(args.threads)
    params = load_params(REPO_ROOT / "params.yaml")
    robot = load_robot_from_params(params)
    rng = np.random.default_rng(0)
    n = args.waypoints
    t = np.linspace(0, 1, n)[:, None]
    w = rng.uniform(2, 8, (1, 6))
    q = robot.home_q + 0.3 * np.sin(w * t)
    qd = 0.3 * w * np.cos(w * t)
    qdd = -0.3 * w**2 * np.sin(w * t)
    facts = {"waypoints": n, "torch_threads": args.threads, "repeats": args.repeats}
    samples: dict[str, list[float]] = {}
    samples["specific_force_jacobian"] = _samples(
        lambda: specific_force_jacobian(robot, q, qd, qdd), args.repeats
    )
    s = specific_force_jacobian(robot, q, qd, qdd).s
    for h, hidden in NETWORKS:
        net = SuctionMLP(h, hidden)
        init_parameters(net, torch.Generator().manual_seed(0))
        con = LearnedSuctionConstraint(robot, net, mass_kg=1.5, d_safe=0.5)
        key = network_key(h, hidden)
        samples[key] = _samples(lambda con=con: con.evaluate(q, qd, qdd), args.repeats)
        samples[key + "_network_only"] = _samples(
            lambda con=con: con.value_and_input_gradient(s), args.repeats
        )
    sheet = SuctionDatasheet.from_settings(
        settings(params, "gripper", GripperSpec), settings(params, "object", ObjectSettings)
    )
    uni = UnimodalConstraint(robot, sheet.unimodal_a_fail(1.5))
    multi = MultimodalConstraint.from_fit(robot, fit_multimodal(sheet, 1.5))
    samples["unimodal"] = _samples(lambda: uni.evaluate(q, qd, qdd), args.repeats)
    samples["multimodal"] = _samples(lambda: multi.evaluate(q, qd, qdd), args.repeats)
    out = record.write_record(args.record, summarise(facts, samples), run)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
