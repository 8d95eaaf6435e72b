"""``gompst lift`` and ``gompst execute``: JSON payloads and exit codes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gompst.cli import main
from gompst.config import REPO_ROOT
from gompst.planner.trajectory import Trajectory

PROBLEM = REPO_ROOT / "conf" / "problem" / "files" / "transport_0.8m.yaml"


def _last_json(capsys):
    out = capsys.readouterr().out.strip().splitlines()
    return json.loads(out[-1])


@pytest.mark.parametrize(
    ("regime", "mass", "angle"), [("strong", "1.5", "30"), ("paper", "1.3", "0")]
)
def test_lift_command_writes_a_log(tmp_path, capsys, regime, mass, angle):
    """A gentle lift holds in either regime's cell (the paper cell: top-down; it drops a 1.5 kg
    block even gently at 30°) and writes its raw log."""
    code = main(
        ["lift", "--mass", mass, "--angle-deg", angle, "--a-max", "4", "--j-max", "40",
         "--seed", "2", "--log-dir", str(tmp_path), "--regime", regime]
    )  # fmt: skip
    payload = _last_json(capsys)
    assert code == 0
    assert payload["failed"] is False
    assert payload["t_fail_s"] is None
    assert payload["peak_specific_force"] > 9.0
    assert (tmp_path / payload["log_dir"].split("/")[-1] / "joints.csv").is_file()


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["--mass", "7", "--angle-deg", "0", "--a-max", "4", "--j-max", "40"], "--mass"),
        (["--mass", "1.3", "--angle-deg", "95", "--a-max", "4", "--j-max", "40"], "--angle-deg"),
        (["--mass", "1.3", "--angle-deg", "0", "--a-max", "-4", "--j-max", "40"], "--a-max"),
    ],
)
def test_lift_bad_input_exit_2(argv, field, capsys):
    assert main(["lift", *argv]) == 2
    assert field in capsys.readouterr().err


def test_execute_command(tmp_path, robot, capsys):
    from gompst.problem import load_problem

    problem = load_problem(PROBLEM)
    q = np.tile(problem.start_q, (6, 1))
    Trajectory(0.024, q, np.zeros_like(q), np.zeros_like(q)).save(tmp_path / "t.npz")
    code = main(
        ["execute", "--traj", str(tmp_path / "t.npz"), "--problem", str(PROBLEM),
         "--mass", "1.3", "--trials", "2", "--seed", "1"]
    )  # fmt: skip
    payload = _last_json(capsys)
    assert code == 0
    assert payload["trials"] == 2
    assert payload["successes"] == 2
    assert payload["collisions"] == 0
    assert [o["outcome"] for o in payload["outcomes"]] == ["held", "held"]
    # joint limits violated -> exit 2 naming the field
    q[2, 2] = 3.5
    Trajectory(0.024, q, np.zeros_like(q), np.zeros_like(q)).save(tmp_path / "bad.npz")
    code = main(
        ["execute", "--traj", str(tmp_path / "bad.npz"), "--problem", str(PROBLEM), "--mass", "1.3"]
    )
    assert code == 2
    assert "'q': waypoint 2 joint 2" in capsys.readouterr().err
    code = main(
        ["execute", "--traj", str(tmp_path / "nope.npz"), "--problem", str(PROBLEM), "--mass", "1"]
    )
    assert code == 2
    assert "not found" in capsys.readouterr().err
