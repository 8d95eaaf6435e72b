"""``gompst lift/execute --backend ur --robot-ip simulated``: the command line end to end."""

from __future__ import annotations

import json

import numpy as np

from gompst.cli import main
from gompst.config import REPO_ROOT
from gompst.data.rawlog import read_raw_log
from gompst.planner.trajectory import Trajectory

PROBLEM = REPO_ROOT / "conf" / "problem" / "files" / "transport_0.8m.yaml"
LIFT = ["lift", "--mass", "1.3", "--angle-deg", "0", "--a-max", "2", "--j-max", "20",
        "--regime", "paper", "--backend", "ur", "--robot-ip", "simulated"]  # fmt: skip


def _last_json(capsys):
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_lift_command_on_the_simulated_ur(tmp_path, capsys):
    assert main([*LIFT, "--log-dir", str(tmp_path)]) == 0
    payload = _last_json(capsys)
    assert payload["failed"] is False
    assert payload["status"] == "held"
    assert read_raw_log(payload["log_dir"]).meta.source == "hardware"


def test_lift_dry_run_prints_the_plan_and_writes_nothing(tmp_path, capsys):
    assert main([*LIFT, "--log-dir", str(tmp_path), "--dry-run"]) == 0
    payload = _last_json(capsys)
    assert payload["status"] == "dry_run"
    assert payload["log_dir"] is None
    assert payload["plan"]["period_s"] == 0.008
    assert payload["plan"]["setpoints"] > 10
    assert list(tmp_path.iterdir()) == []


def test_hardware_flags_need_the_ur_backend(capsys):
    assert main(["lift", "--mass", "1.3", "--angle-deg", "0", "--a-max", "2", "--j-max", "20",
                 "--dry-run"]) == 2  # fmt: skip
    assert "--dry-run needs --backend ur" in capsys.readouterr().err


def test_execute_command_on_the_simulated_ur(tmp_path, capsys):
    """A planned-like trajectory (rest-to-rest quintic from the problem's start) executed twice;
    each trial's raw log is a valid hardware log."""
    from gompst.problem import load_problem

    problem = load_problem(PROBLEM)
    n, t_step = 26, 0.024
    s = np.linspace(0.0, 1.0, n)
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    dblend = (30 * s**2 - 60 * s**3 + 30 * s**4) / ((n - 1) * t_step)
    ddblend = (60 * s - 180 * s**2 + 120 * s**3) / ((n - 1) * t_step) ** 2
    delta = np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    q = problem.start_q + blend[:, None] * delta
    Trajectory(t_step, q, dblend[:, None] * delta, ddblend[:, None] * delta).save(
        tmp_path / "t.npz"
    )
    argv = ["execute", "--traj", str(tmp_path / "t.npz"), "--problem", str(PROBLEM),
            "--mass", "1.3", "--trials", "2", "--regime", "paper", "--backend", "ur",
            "--robot-ip", "simulated", "--log-dir", str(tmp_path / "logs")]  # fmt: skip
    assert main(argv) == 0
    payload = _last_json(capsys)
    assert payload["trials"] == 2
    assert [o["outcome"] for o in payload["outcomes"]] == ["held", "held"]
    logs = sorted((tmp_path / "logs").iterdir())
    assert [p.name for p in logs] == ["exec_t_m1.300_t0", "exec_t_m1.300_t1"]
    for path in logs:
        raw = read_raw_log(path)
        assert raw.meta.extra["kind"] == "execute"
        assert raw.meta.extra["pressure_loss"]["failed"] is False


def test_collect_lift_and_evaluate_executor_on_the_simulated_ur(tmp_path):
    """What the collect and evaluate stages run with experiment.cell_backend: ur."""
    from omegaconf import OmegaConf

    from gompst.config import compose_params, regime_view
    from gompst.hardware.collection import URLift, cell_backend, execute_on_ur
    from gompst.problem import load_problem
    from gompst.robot.model import load_robot_from_params

    params = regime_view(compose_params(["experiment.cell_backend=ur",
                                         "hardware.robot_ip=simulated"]), "paper")  # fmt: skip
    assert cell_backend(params) == "ur"
    lift = URLift(OmegaConf.to_container(params, resolve=True))
    outcome = lift(1.3, 0.0, 2.0, 20.0, 0, tmp_path)
    assert (outcome.failed, outcome.status) == (False, "held")
    assert (tmp_path / outcome.lift_id / "meta.json").is_file()
    problem = load_problem(PROBLEM)
    q = np.tile(problem.start_q, (6, 1))
    traj = Trajectory(0.024, q, np.zeros_like(q), np.zeros_like(q))
    robot = load_robot_from_params(params)
    results = execute_on_ur(traj, robot, params, 1.3, 1, problem=problem)
    assert [r.outcome.value for r in results] == ["held"]
