"""Scaling of the batch seam: the tiny experiment's collection and evaluation on 1 and 2 local
workers and on a two-node Ray cluster started on this machine (one CPU per node).

    python benchmarks/scaling.py [--repeats 3] [--lifts-per-walk N] [--record FILE]

The work is the tiny experiment's (paper regime): its boundary search (2 masses x 2 angles on a
6 x 6 grid, whole walks unless ``--lifts-per-walk``) and the execution of J-GOMP's trajectories
of every problem at 1.3, 1.5 and 1.7 kg, 5 trials each (planned once, in this process, before
the timing). Every
configuration runs the same cases; the script checks that the results agree. Prints, per
configuration, the median wall time (worker start-up included, as a stage sees it), lifts/s,
trials/s and the ratio to one local worker, then a JSON summary as the last line. The Ray
cluster (``ray start --head --block`` and a second ``ray start --address=... --block``) is
stopped at the end, also on error, by terminating the processes this script started.
``--record`` also writes the summary with the command, machine and load (``benchmarks/record.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import record
from omegaconf import OmegaConf

from gompst.cell.collection import CellLift
from gompst.config import compose_params, regime_view, settings
from gompst.data.collect import CollectConfig, collect
from gompst.experiments.cases import build_cases
from gompst.experiments.evaluate import evaluate_all, evaluation_tasks
from gompst.experiments.planning import plan_all
from gompst.parallel import Backend, RaySettings

TRIALS = 5  # per trajectory and mass, as in the paper


def tiny_params(lifts_per_walk: int | None) -> dict:
    cfg = OmegaConf.to_container(regime_view(compose_params(["experiment=tiny"]), "paper"))
    cfg["experiment"].update(
        problems=["transport_0.8m", "transport_0.9m", "transport_1.0m"],
        masses_kg=[1.3, 1.5, 1.7],
        baselines=["jgomp"],
        gompst_variants=[],
    )
    cfg["collect"]["max_lifts_per_walk"] = lifts_per_walk
    return cfg


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LocalCluster:
    """``ray start --head --num-cpus=1`` and one more ``ray start --address=... --num-cpus=1`` on
    this machine, in the foreground (``--block``) so that stopping them stops exactly them. Ray
    2.61 starts clusters with token authentication: unless ``RAY_AUTH_TOKEN`` is set, a fresh
    token for this cluster alone is put in this process's environment (which the nodes inherit)
    while the cluster runs."""

    def __init__(self, temp_dir: Path) -> None:
        self.port = free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.temp_dir = temp_dir
        self.procs: list[subprocess.Popen] = []
        self._own_token = False

    def _start(self, *args: str) -> None:
        ray_cli = str(Path(sys.executable).parent / "ray")
        cmd = [ray_cli, "start", "--block", "--num-cpus=1", "--disable-usage-stats", *args]
        log = (self.temp_dir / f"node{len(self.procs)}.log").open("w")
        self.procs.append(
            subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        )

    def __enter__(self) -> LocalCluster:
        import ray

        if not os.environ.get("RAY_AUTH_TOKEN"):
            os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
            self._own_token = True
        self._start(
            "--head",
            f"--port={self.port}",
            "--node-ip-address=127.0.0.1",
            "--include-dashboard=false",
            f"--temp-dir={self.temp_dir}",
        )
        self._wait_for_cpus(ray, 1)
        self._start(f"--address={self.address}", "--node-ip-address=127.0.0.1")
        self._wait_for_cpus(ray, 2)
        return self

    def _wait_for_cpus(self, ray, cpus: int, timeout_s: float = 180.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if any(p.poll() is not None for p in self.procs):
                raise RuntimeError(f"a ray node exited; see {self.temp_dir}/node*.log")
            try:
                if not ray.is_initialized():
                    ray.init(address=self.address, logging_level="WARNING")
                alive = [n for n in ray.nodes() if n["Alive"]]
                if sum(n["Resources"].get("CPU", 0) for n in alive) >= cpus:
                    return
            except ConnectionError:
                pass
            time.sleep(1.0)
        raise RuntimeError(f"the ray cluster did not reach {cpus} CPUs in {timeout_s:.0f} s")

    def __exit__(self, *exc) -> None:
        import ray

        if ray.is_initialized():
            ray.shutdown()
        for proc in reversed(self.procs):  # the worker node first, then the head
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
                try:
                    proc.wait(timeout=60)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
        if self._own_token:
            os.environ.pop("RAY_AUTH_TOKEN", None)


def run_once(params: dict, backend: Backend, tasks: list, root: Path) -> dict:
    cfg = OmegaConf.create(params)
    collect_cfg = settings(cfg, "collect", CollectConfig)
    t0 = time.perf_counter()
    lifts = collect(collect_cfg, root / "raw", CellLift(params), False, backend)
    t1 = time.perf_counter()
    params = {**params, "experiment": {**params["experiment"], "backend": backend.kind}}
    cfg = OmegaConf.create(params)
    trials = evaluate_all(tasks, cfg, trials=TRIALS, base_seed=11, workers=backend.workers)
    t2 = time.perf_counter()
    return {
        "collect_s": t1 - t0,
        "evaluate_s": t2 - t1,
        "lifts": len(lifts),
        "trials": len(trials),
        "lift_table": lifts.drop(columns="wall_s").to_csv(),
        "trial_table": trials.to_csv(),
    }


def summarise(results: dict[str, list[dict]], repeats: int) -> dict:
    """Per configuration of ``results`` (its runs' ``collect_s``, ``evaluate_s``, ``lifts``,
    ``trials``): median wall times, rates and the ratio to the first configuration (one local
    worker); prints the table."""
    reference = next(iter(results.values()))[0]
    summary: dict = {
        "repeats": repeats,
        "lifts": reference["lifts"],
        "trials": reference["trials"],
        "trials_per_case": TRIALS,
        "configs": {},
    }
    base = None
    print(f"{reference['lifts']} lifts, {reference['trials']} trials; medians of {repeats}")
    print(
        f"{'configuration':<24}{'collect s':>10}{'lifts/s':>9}{'ratio':>7}"
        f"{'evaluate s':>12}{'trials/s':>10}{'ratio':>7}"
    )
    for name, runs in results.items():
        c = statistics.median(r["collect_s"] for r in runs)
        e = statistics.median(r["evaluate_s"] for r in runs)
        lps, tps = reference["lifts"] / c, reference["trials"] / e
        base = base or (lps, tps)
        summary["configs"][name] = {
            "collect_s": c,
            "lifts_per_s": lps,
            "collect_ratio": lps / base[0],
            "evaluate_s": e,
            "trials_per_s": tps,
            "evaluate_ratio": tps / base[1],
            "runs": [{"collect_s": r["collect_s"], "evaluate_s": r["evaluate_s"]} for r in runs],
        }
        print(
            f"{name:<24}{c:>10.1f}{lps:>9.2f}{lps / base[0]:>7.2f}"
            f"{e:>12.1f}{tps:>10.2f}{tps / base[1]:>7.2f}"
        )
    return summary


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--lifts-per-walk", type=int, default=None, help="default: whole walks")
    record.add_record_argument(ap, "scaling")
    return ap


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    started = record.start()
    params = tiny_params(args.lifts_per_walk)
    cfg = OmegaConf.create(params)
    work = Path(tempfile.mkdtemp(prefix="gompst-scaling-"))
    cases = build_cases(cfg)
    jgomp = [p for p in cases.table_plans if p.variant.method == "jgomp"]
    plans = plan_all(jgomp, cfg, work / "plans", work / "plans", 1.7, workers=1)
    tasks = evaluation_tasks([e for e in cases.evaluations if e.variant.method == "jgomp"], plans)
    results: dict[str, list[dict]] = {}
    try:
        with LocalCluster(Path(tempfile.mkdtemp(prefix="gompst-ray-"))) as cluster:
            configs = {
                "local, 1 worker": Backend("local", 1),
                "local, 2 workers": Backend("local", 2),
                "ray, 2 nodes x 1 CPU": Backend(
                    "ray", 1, RaySettings(cluster.address, None, 1, {})
                ),
            }
            for rep in range(args.repeats):
                for i, (name, backend) in enumerate(configs.items()):
                    run = run_once(params, backend, tasks, work / f"run{rep}-{i}")
                    results.setdefault(name, []).append(run)
                    print(
                        f"  {name:<22} run {rep}: collect {run['collect_s']:.1f} s, "
                        f"evaluate {run['evaluate_s']:.1f} s",
                        flush=True,
                    )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    reference = results["local, 1 worker"][0]
    for name, runs in results.items():
        for run in runs:
            if (run["lift_table"], run["trial_table"]) != (
                reference["lift_table"],
                reference["trial_table"],
            ):
                raise SystemExit(f"{name}: results differ from one local worker")
    summary = summarise(results, args.repeats)
    out = record.write_record(args.record, summary, started)
    load = out["load_average"]
    print(f"load average before {load['before'][0]:.2f}, after {load['after'][0]:.2f}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
