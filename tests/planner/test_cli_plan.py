"""``gompst plan``: JSON output, trajectory file, exit codes 2 (bad input) and 3 (infeasible)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from gompst.cli import EXIT_BAD_INPUT, EXIT_INFEASIBLE, EXIT_OK, main
from gompst.config import REPO_ROOT
from gompst.planner.trajectory import Trajectory

PAPER = REPO_ROOT / "conf" / "problem" / "files"


def _run(capsys, *argv):
    code = main(["plan", *map(str, argv)])
    out = capsys.readouterr()
    payload = json.loads(out.out.strip().splitlines()[-1])
    return code, payload, out.err


def _problem(tmp_path, name="p", **changes):
    raw = yaml.safe_load((PAPER / "transport_0.9m.yaml").read_text())
    raw.update(changes)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_plan_paper_problem_writes_trajectory(tmp_path, capsys):
    out = tmp_path / "traj.npz"
    code, payload, _ = _run(
        capsys, "--problem", PAPER / "transport_0.9m.yaml", "--planner", "jgomp", "--out", out
    )
    assert code == EXIT_OK
    assert payload["feasible"] is True
    for key in ("motion_time_s", "compute_time_s", "horizon", "t_step", "qp_solves"):
        assert key in payload
    traj = Trajectory.load(out)
    assert traj.horizon == payload["horizon"]
    assert traj.t_step_s == pytest.approx(payload["t_step"])
    assert payload["motion_time_s"] == pytest.approx(traj.motion_time_s)
    assert traj.metadata["planner"] == "jgomp"


def test_malformed_problem_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nstart_q: [1, 2]\n")
    code, payload, err = _run(capsys, "--problem", bad, "--planner", "jgomp", "--out", "o.npz")
    assert code == EXIT_BAD_INPUT
    assert "bad.yaml" in payload["error"]
    assert "bad.yaml" in err


def test_start_outside_joint_limits_exits_2(tmp_path, capsys):
    path = _problem(tmp_path, start_q=[0.0, -1.0, 9.0, -1.5, -1.57, 0.0])
    code, payload, _ = _run(capsys, "--problem", path, "--planner", "jgomp", "--out", "o.npz")
    assert code == EXIT_BAD_INPUT
    assert "start_q" in payload["error"]
    assert "limits" in payload["error"]


def test_goal_out_of_reach_exits_2(tmp_path, capsys):
    goal = {"type": "pose", "position": [2.5, 0.0, 0.3], "rpy": [np.pi, 0.0, 0.0]}
    path = _problem(tmp_path, goal=goal)
    code, payload, _ = _run(capsys, "--problem", path, "--planner", "jgomp", "--out", "o.npz")
    assert code == EXIT_BAD_INPUT
    assert "out of reach" in payload["error"]


def test_model_for_another_t_step_exits_2(tmp_path, capsys, shear_model_writer):
    model = tmp_path / "m" / "model.pt"
    shear_model_writer(model, h=6, t_step_s=0.016, threshold_m_s2=12.0)
    code, payload, _ = _run(
        capsys,
        "--problem",
        PAPER / "transport_0.9m.yaml",
        "--planner",
        "gompst",
        "--model",
        model,
        "--mass",
        1.5,
        "--d-safe",
        0.5,
        "--out",
        tmp_path / "o.npz",
    )
    assert code == EXIT_BAD_INPUT
    assert "t_step" in payload["error"]


def test_missing_model_file_exits_2(tmp_path, capsys):
    code, payload, _ = _run(
        capsys,
        "--problem",
        PAPER / "transport_0.9m.yaml",
        "--planner",
        "gompst",
        "--model",
        tmp_path / "none.pt",
        "--out",
        tmp_path / "o.npz",
    )
    assert code == EXIT_BAD_INPUT
    assert "none.pt" in payload["error"]


def test_goal_in_collision_exits_3(tmp_path, capsys, robot):
    raw = yaml.safe_load((PAPER / "transport_0.9m.yaml").read_text())
    goal_tool = robot.tool_pose(np.asarray(raw["goal"]["q"])).translation
    box = {"name": "intruder", "center": [float(v) for v in goal_tool], "size": [0.1, 0.1, 0.1]}
    path = _problem(tmp_path, obstacles=[*raw["obstacles"], box])
    out = tmp_path / "o.npz"
    code, payload, _ = _run(capsys, "--problem", path, "--planner", "jgomp", "--out", out)
    assert code == EXIT_INFEASIBLE
    assert payload["feasible"] is False
    assert "goal" in payload["reason"]
    assert "collision" in payload["reason"]
    assert not out.exists()


def test_plan_breaking_the_margin_between_waypoints_exits_3(tmp_path, capsys, monkeypatch):
    """Planner rows at the waypoints only (the behaviour before issue 23), the final check on the
    1 ms setpoint stream as configured: J-GOMP's 0.9 m plan dips ~4 mm into the margin between
    waypoints, and ``gompst plan`` refuses it, naming the instant and the pair."""
    import gompst.constraints.collision as collision

    class WaypointRowsOnly(collision.CollisionConstraint):
        def __init__(self, *args, **kwargs):
            kwargs["stream_period_s"] = None
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(collision, "CollisionConstraint", WaypointRowsOnly)
    out = tmp_path / "traj.npz"
    code, payload, _ = _run(
        capsys, "--problem", PAPER / "transport_0.9m.yaml", "--planner", "jgomp", "--out", out
    )
    assert code == EXIT_INFEASIBLE
    assert payload["feasible"] is False
    assert "final check failed" in payload["reason"]
    assert "collision violated" in payload["reason"]
    assert "setpoint" in payload["reason"]
    assert "|obstacle" in payload["reason"]
    assert not out.exists()
