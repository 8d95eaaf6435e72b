"""Levenberg–Marquardt IK of the suction tool frame."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from gompst.robot.ik import IKStatus, UnreachablePose, solve_ik, solve_ik_or_raise


def _well_conditioned_q(robot, rng, data, min_sigma: float = 0.02) -> np.ndarray:
    """Random q inside the limits, away from kinematic singularities (σ_min(J) ≥ min_sigma)."""
    while True:
        q = rng.uniform(robot.q_min, robot.q_max)
        jac = pin.computeFrameJacobian(
            robot.model, data, q, robot.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        if np.linalg.svd(jac, compute_uv=False)[-1] >= min_sigma:
            return q


def _rotation_angle(r_a: np.ndarray, r_b: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(r_a.T @ r_b)))


def test_recovers_random_fk_poses_from_near_seeds(robot):
    rng = np.random.default_rng(2024)
    data = robot.new_data()
    iterations = []
    for _ in range(150):
        q_true = _well_conditioned_q(robot, rng, data)
        target = robot.tool_pose(q_true, data)
        seed = q_true + rng.normal(0.0, 0.1, 6)
        result = solve_ik(robot, target, seed, data=data)
        assert result.status is IKStatus.SUCCESS, result
        reached = robot.tool_pose(result.q, data)
        assert np.linalg.norm(reached.translation - target.translation) <= 1e-6
        assert _rotation_angle(reached.rotation, target.rotation) <= 1e-6
        assert robot.within_position_limits(result.q)
        iterations.append(result.iterations)
    # From a near seed LM converges in a handful of iterations (what makes it fast at 125 Hz).
    assert np.median(iterations) <= 6


def test_recovers_random_fk_poses_from_home_with_restarts(robot):
    rng = np.random.default_rng(77)
    data = robot.new_data()
    successes = 0
    n = 100
    for _ in range(n):
        q_true = _well_conditioned_q(robot, rng, data, min_sigma=0.05)
        target = robot.tool_pose(q_true, data)
        result = solve_ik(robot, target, robot.home_q, data=data, rng=rng)
        if result.ok:
            successes += 1
            reached = robot.tool_pose(result.q, data)
            assert np.linalg.norm(reached.translation - target.translation) <= 1e-6
            assert robot.within_position_limits(result.q)
    assert successes >= 97, successes


def test_out_of_reach_pose_fails_clearly(robot):
    target = pin.SE3(np.eye(3), np.array([2.5, 0.0, 0.4]))
    result = solve_ik(robot, target, robot.home_q, restarts=3)
    assert result.status is IKStatus.UNREACHABLE
    assert not result.ok
    assert result.position_error_m > 1.0  # the UR5 reaches ~0.85 m (+ tool)
    assert robot.within_position_limits(result.q)
    with pytest.raises(UnreachablePose, match=r"xyz=\[2\.5"):
        solve_ik_or_raise(robot, target, robot.home_q, restarts=3)


def test_solve_ik_or_raise_returns_q(robot):
    target = robot.tool_pose(robot.home_q + 0.1)
    q = solve_ik_or_raise(robot, target, robot.home_q)
    np.testing.assert_allclose(robot.tool_pose(q).translation, target.translation, atol=1e-6)


def test_free_axis_rotation_leaves_yaw_free(robot):
    rng = np.random.default_rng(31)
    data = robot.new_data()
    for _ in range(40):
        q_true = _well_conditioned_q(robot, rng, data)
        pose = robot.tool_pose(q_true, data)
        yaw = rng.uniform(0.5, 3.0)
        target = pose * pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, yaw), np.zeros(3))
        seed = q_true + rng.normal(0.0, 0.02, 6)
        free = solve_ik(robot, target, seed, free_axis_rotation=True, data=data)
        assert free.ok, free
        reached = robot.tool_pose(free.q, data)
        np.testing.assert_allclose(reached.translation, target.translation, atol=1e-6)
        # Suction axis matches ...
        assert reached.rotation[:, 2] @ target.rotation[:, 2] == pytest.approx(1.0, abs=1e-10)
        # ... but the yaw stays near the seed's instead of turning to the target's.
        residual_yaw = _rotation_angle(reached.rotation, target.rotation)
        assert residual_yaw == pytest.approx(yaw, abs=0.15)
        # With full orientation the same target is reached exactly.
        full = solve_ik(robot, target, seed, data=data)
        assert full.ok
        assert _rotation_angle(robot.tool_pose(full.q, data).rotation, target.rotation) < 1e-6


def test_free_axis_tilt_still_enforced(robot):
    pose = robot.tool_pose(robot.home_q)
    tilted = pose * pin.SE3(pin.rpy.rpyToMatrix(0.3, 0.0, 0.0), np.zeros(3))
    result = solve_ik(robot, tilted, robot.home_q, free_axis_rotation=True)
    assert result.ok
    z = robot.tool_pose(result.q).rotation[:, 2]
    assert z @ tilted.rotation[:, 2] == pytest.approx(1.0, abs=1e-10)
    assert z @ pose.rotation[:, 2] == pytest.approx(np.cos(0.3), abs=1e-8)


def test_respects_joint_limits(robot):
    """A pose reachable only past a limit fails with JOINT_LIMITS and q held on the bound."""
    narrow = dataclasses.replace(robot, q_min=robot.home_q - 0.1, q_max=robot.home_q + 0.1)
    q = robot.home_q.copy()
    q[0] += 0.5  # shoulder pan beyond its narrowed range
    target = robot.tool_pose(q)
    result = solve_ik(narrow, target, narrow.home_q, restarts=4)
    assert result.status is IKStatus.JOINT_LIMITS
    assert narrow.within_position_limits(result.q)
    assert result.q[0] == pytest.approx(narrow.q_max[0])
    # With the real limits the same pose is reachable.
    assert solve_ik(robot, target, robot.home_q).ok


@pytest.mark.parametrize("seed", [np.zeros(5), np.full(6, np.nan)])
def test_bad_seed_raises(robot, seed):
    with pytest.raises(ValueError, match="q_seed"):
        solve_ik(robot, pin.SE3.Identity(), seed)


def test_bad_target_type_raises(robot):
    with pytest.raises(TypeError, match="SE3"):
        solve_ik(robot, np.eye(4), robot.home_q)
