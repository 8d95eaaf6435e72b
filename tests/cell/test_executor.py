"""Executing planned trajectories: resampling, limit checks, typed trial outcomes."""

from __future__ import annotations

import numpy as np
import pytest

from gompst.cell.executor import Executor, Outcome, check_trajectory, execute, resample
from gompst.cell.lift import CellInputError
from gompst.planner.trajectory import Trajectory
from gompst.robot.collision import Box


def _random_traj(rng, h=12, t_step=0.024):
    q = np.cumsum(rng.normal(scale=0.02, size=(h + 1, 6)), axis=0)
    qd = rng.normal(scale=0.3, size=(h + 1, 6))
    qdd = rng.normal(scale=2.0, size=(h + 1, 6))
    return Trajectory(t_step, q, qd, qdd)


def test_quintic_resampling_is_exact_at_waypoints_and_smooth():
    rng = np.random.default_rng(5)
    for t_step in (0.024, 0.016, 0.04):
        traj = _random_traj(rng, t_step=t_step)
        sp = resample(traj, 0.008)
        t = np.arange(sp.q.shape[0]) * 0.008
        t[-1] = min(t[-1], traj.motion_time_s)
        for k in range(traj.horizon + 1):
            i = np.flatnonzero(np.isclose(t, k * t_step))
            if len(i):
                assert np.allclose(sp.q[i[0]], traj.q[k], atol=1e-12)
                assert np.allclose(sp.qd[i[0]], traj.qd[k], atol=1e-9)
                assert np.allclose(sp.qdd[i[0]], traj.qdd[k], atol=1e-7)
        assert sp.duration_s == pytest.approx(traj.motion_time_s)
        # consistency of the interpolant: velocity is the derivative of position
        fine = resample(traj, 2e-5)
        fd = (fine.q[2:] - fine.q[:-2]) / 4e-5
        assert np.allclose(fd, fine.qd[1:-1], atol=1e-4)
        inner = np.abs(np.remainder(np.arange(1, len(fine.q) - 1) * 2e-5 + 1e-4, t_step)) > 2e-4
        fd = (fine.qd[2:] - fine.qd[:-2]) / 4e-5  # away from the waypoints (jerk jumps there)
        assert np.allclose(fd[inner], fine.qdd[1:-1][inner], atol=0.05)


def test_trajectory_outside_limits_is_rejected_naming_the_field(robot):
    q = np.tile(robot.home_q, (5, 1))
    z = np.zeros_like(q)
    check_trajectory(Trajectory(0.024, q, z, z), robot)
    bad_q = q.copy()
    bad_q[3, 2] = 4.0
    with pytest.raises(CellInputError, match=r"'q': waypoint 3 joint 2"):
        check_trajectory(Trajectory(0.024, bad_q, z, z), robot)
    bad_qd = z.copy()
    bad_qd[1, 4] = 5.0
    with pytest.raises(CellInputError, match=r"'qd': waypoint 1 joint 4"):
        check_trajectory(Trajectory(0.024, q, bad_qd, z), robot)


def _hold_traj(runner):
    q0 = runner.joint_path(0.0)(0.0)
    q = np.tile(q0, (11, 1))
    return Trajectory(0.024, q, np.zeros_like(q), np.zeros_like(q))


def test_still_trajectory_is_held_and_trials_are_seeded(robot, params, runner):
    traj = _hold_traj(runner)
    results = execute(traj, robot, params, 1.5, trials=2, seed=3)
    assert [r.outcome for r in results] == [Outcome.HELD, Outcome.HELD]
    assert all(r.success and r.t_fail_s is None for r in results)
    assert results[0].seed == (3, 0)
    assert results[1].seed == (3, 1)
    assert results[0].to_dict()["outcome"] == "held"


def test_collision_with_an_obstacle_is_reported(robot, cell, runner):
    traj = _hold_traj(runner)
    start = cell.lift.start(0.0)
    # a box the block (below the tool) sits in
    box = Box("post", start - np.array([0.0, 0.0, 0.03]), np.array([0.05, 0.05, 0.04]))
    result = Executor(robot, cell, [box]).execute(traj, 1.3, trials=1, seed=0)[0]
    assert result.outcome is Outcome.COLLISION
    assert result.collided_with == ("block", "post")
    assert result.min_clearance_m < 0.0  # the executed block penetrates the post
    assert result.clearance.body == "block"
    assert result.clearance.obstacle == "post"


def test_executed_clearance_matches_the_planners_model_at_rest(robot, cell, runner):
    """A box 25 mm beside the held block: the trial's clearance (simulated arm and block poses)
    is the planner's collision-model distance at the commanded configuration, up to the servo's
    steady-state error and the block's seat in the cups (< 2 mm), with the same pair."""
    from gompst.robot.collision import CollisionModel
    from gompst.robot.model import BlockSpec

    traj = _hold_traj(runner)
    q0 = traj.q[0]
    block = BlockSpec.steel(1.3, (0.1, 0.1), 7850.0)
    side = robot.tool_pose(q0).rotation[:, 0]
    centre = robot.tool_pose(q0).translation + side * (0.05 + 0.02 + 0.025)
    box = Box("post", centre, np.array([0.04, 0.04, 0.04]))
    model = CollisionModel.build(robot, block, [box], broad_phase_m=np.inf)
    planned = model.distances(q0)
    result = Executor(robot, cell, [box]).execute(traj, 1.3, trials=1, seed=0)[0]
    assert result.outcome is Outcome.HELD
    nearest = model.pair_names[int(np.argmin(planned))]
    assert f"{result.clearance.body}|{result.clearance.obstacle}" == nearest
    assert result.min_clearance_m == pytest.approx(planned.min(), abs=2e-3)
    assert result.to_dict()["min_clearance_m"] == result.min_clearance_m
    assert Executor(robot, cell).execute(traj, 1.3, 1, 0)[0].clearance is None


def test_bad_mass_and_trials(robot, cell, runner):
    traj = _hold_traj(runner)
    ex = Executor(robot, cell)
    with pytest.raises(CellInputError, match="mass_kg"):
        ex.execute(traj, -1.0, 1, 0)
    with pytest.raises(CellInputError, match="trials"):
        ex.execute(traj, 1.3, 0, 0)
