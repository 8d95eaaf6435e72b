"""The collision constraint adapter: nearest-pair rows, values and q-Jacobians."""

from __future__ import annotations

import numpy as np
import pytest

from gompst.constraints.base import TrajectoryConstraint
from gompst.constraints.collision import CollisionConstraint
from gompst.robot.collision import Box, CollisionModel
from gompst.robot.model import BlockSpec


@pytest.fixture(scope="module")
def scene(robot):
    block = BlockSpec.steel(1.5, (0.1, 0.1), 7850.0)
    obstacles = [
        Box("wall", center=[0.35, 0.1, 0.15], size=[0.1, 0.3, 0.3]),
        Box("post", center=[-0.3, 0.35, 0.2], size=[0.08, 0.08, 0.4]),
    ]
    return CollisionModel.build(robot, block, obstacles, broad_phase_m=np.inf)


def test_rows_are_the_nearest_pairs(robot, scene):
    c = CollisionConstraint(scene, margin_m=0.02, pairs_per_waypoint=3)
    assert isinstance(c, TrajectoryConstraint)
    rng = np.random.default_rng(0)
    q = robot.home_q + rng.uniform(-0.8, 0.8, (7, 6))
    z = np.zeros_like(q)
    cv = c.evaluate(q, z, z)
    assert cv.value.shape == (21,)
    assert cv.index.shape == (21, 1)
    np.testing.assert_array_equal(cv.index[:, 0], np.repeat(np.arange(7), 3))
    d_all = scene.distances_batch(q)
    expected = np.sort(d_all, axis=1)[:, :3].ravel()
    np.testing.assert_allclose(-cv.value, expected, atol=1e-12)
    np.testing.assert_allclose(cv.upper, -0.02)
    assert np.all(cv.jacobian[:, :, 6:] == 0.0)  # q columns only
    np.testing.assert_allclose(c.values(q, z, z).value, cv.value)


@pytest.mark.parametrize("seed", range(4))
def test_jacobian_matches_finite_differences(robot, scene, seed):
    c = CollisionConstraint(scene, margin_m=0.0, pairs_per_waypoint=2)
    rng = np.random.default_rng(seed)
    q = (robot.home_q + rng.uniform(-0.8, 0.8, 6))[None, :]
    z = np.zeros_like(q)
    cv = c.evaluate(q, z, z)
    labels = c.values(q, z, z).labels
    eps = 1e-6
    for row in range(cv.value.shape[0]):
        name = labels[row].split(": ", 1)[1]
        p = scene.pair_names.index(name)
        num = np.zeros(6)
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = eps
            num[j] = -(scene.distances(q[0] + dq)[p] - scene.distances(q[0] - dq)[p]) / (2 * eps)
        np.testing.assert_allclose(cv.jacobian[row, 0, :6], num, atol=2e-5, rtol=1e-3)


def test_bad_arguments(scene):
    with pytest.raises(ValueError, match="pairs_per_waypoint"):
        CollisionConstraint(scene, 0.01, pairs_per_waypoint=0)
    with pytest.raises(ValueError, match="margin"):
        CollisionConstraint(scene, float("nan"))
