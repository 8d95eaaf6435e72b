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


# ---------------------------------------------------------------- rows on the setpoint stream
T_STEP = 0.024
PERIOD = 0.002


def _moving(robot, rng, n=5):
    """(n, 6) waypoints near home with random velocities and accelerations."""
    q = robot.home_q + rng.uniform(-0.6, 0.6, 6) + np.cumsum(rng.uniform(-0.05, 0.05, (n, 6)), 0)
    return q, rng.uniform(-1.5, 1.5, (n, 6)), rng.uniform(-8.0, 8.0, (n, 6))


def test_stream_is_the_executors_resampling(robot, scene):
    from gompst.robot.interpolation import stream_of

    c = CollisionConstraint(scene, 0.01, 3, t_step_s=T_STEP, stream_period_s=PERIOD)
    q, qd, qdd = _moving(robot, np.random.default_rng(1))
    _, expected, _, _ = stream_of(T_STEP, q, qd, qdd, PERIOD)
    np.testing.assert_allclose(c.stream(q, qd, qdd), expected, atol=1e-12)
    assert c.jacobian_columns == tuple(range(6))


@pytest.mark.parametrize("margin", [0.3, 0.02])
@pytest.mark.parametrize("seed", range(4))
def test_stream_rows_are_each_steps_worst_samples(robot, scene, seed, margin):
    """Row values against a brute-force evaluation of every pair at every stream sample: row k
    of a step is the step's k-th nearest pair at its worst sample — exactly wherever that is
    within ``margin + EXACT_WITHIN_M`` (a large margin: every row), else no nearer than that."""
    from gompst.constraints.collision import EXACT_WITHIN_M

    c = CollisionConstraint(scene, margin, 2, t_step_s=T_STEP, stream_period_s=PERIOD)
    q, qd, qdd = _moving(robot, np.random.default_rng(seed))
    n, s = q.shape[0], c.samples
    d = scene.distances_batch(c.stream(q, qd, qdd))  # exact, every pair
    steps = [d[g * s : (g + 1) * s] for g in range(n - 1)] + [d[-1:]]
    cv = c.values(q, qd, qdd)
    got = -cv.value.reshape(n, 2)
    compared = 0
    for g, block in enumerate(steps):
        near = np.sort(block.min(axis=0))[:2]
        exact = near < margin + EXACT_WITHIN_M
        np.testing.assert_allclose(got[g][exact], near[exact], atol=1e-9)
        assert np.all(got[g][~exact] >= margin + EXACT_WITHIN_M - 1e-9)
        compared += int(exact.sum())
    if margin > 0.1:
        assert compared == 2 * n
    np.testing.assert_array_equal(cv.index[:, 0], np.repeat(np.arange(n), 2))
    np.testing.assert_array_equal(cv.index[:, 1], np.minimum(np.repeat(np.arange(n), 2) + 1, n - 1))
    # a linearisation re-measures its rows: the same where exact, never below a bound
    ev = c.evaluate(q, qd, qdd)
    near = -cv.value < margin + EXACT_WITHIN_M
    np.testing.assert_allclose(ev.value[near], cv.value[near], atol=1e-12)
    assert np.all(-ev.value >= -cv.value - 1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_stream_jacobian_matches_finite_differences(robot, scene, seed):
    """∂(row)/∂(q, q̇, q̈) of both window waypoints, against central differences of the row's
    distance at its own sample (fixed pair and sample)."""
    from gompst.robot.interpolation import hermite_weights

    c = CollisionConstraint(
        scene, 0.0, 2, t_step_s=T_STEP, stream_period_s=PERIOD, velocity_terms=True
    )
    q, qd, qdd = _moving(robot, np.random.default_rng(10 + seed), n=3)
    planner_rows = CollisionConstraint(scene, 0.0, 2, t_step_s=T_STEP, stream_period_s=PERIOD)
    q_only = planner_rows.evaluate(q, qd, qdd)
    assert planner_rows.jacobian_columns == tuple(range(6))
    cv = c.evaluate(q, qd, qdd)
    labels = c.values(q, qd, qdd).labels
    x = np.concatenate([q, qd, qdd], axis=1)  # (n, 18)
    eps = 1e-6
    for row in range(cv.value.shape[0]):
        head, name = labels[row].split("): ", 1)
        p = scene.pair_names.index(name)
        step, sample = cv.index[row, 0], int(head.split("sample ")[1].split("/")[0])
        w = hermite_weights(np.array([sample / c.samples]))[0]

        def dist(xx, step=step, w=w, p=p):
            a, b = xx[step], xx[min(step + 1, len(xx) - 1)]
            h = T_STEP
            if step == len(xx) - 1:
                qs = a[:6]
            else:
                terms = [a[:6], h * a[6:12], h * h * a[12:], b[:6], h * b[6:12], h * h * b[12:]]
                qs = sum(wk * t for wk, t in zip(w, terms, strict=True))
            return scene.distances(qs)[p]

        for slot in range(2):
            wp = cv.index[row, slot]
            if slot == 1 and wp == cv.index[row, 0]:
                assert np.all(cv.jacobian[row, 1] == 0.0)
                continue
            num = np.zeros(18)
            for k in range(18):
                xp, xm = x.copy(), x.copy()
                xp[wp, k] += eps
                xm[wp, k] -= eps
                num[k] = -(dist(xp) - dist(xm)) / (2 * eps)
            np.testing.assert_allclose(cv.jacobian[row, slot], num, atol=2e-5, rtol=1e-3)
            # the planner's rows: the same q partials, nothing in the q̇, q̈ columns
            np.testing.assert_allclose(
                q_only.jacobian[row, slot, :6], num[:6], atol=2e-5, rtol=1e-3
            )
            assert np.all(q_only.jacobian[row, slot, 6:] == 0.0)


def test_lever_arms_bound_the_distance_change(robot, scene):
    """|d_p(q₁) − d_p(q₂)| ≤ lever_arms[p] · |q₁ − q₂| on random configuration pairs."""
    rng = np.random.default_rng(7)
    q1 = robot.home_q + rng.uniform(-1.0, 1.0, (200, 6))
    q2 = q1 + rng.normal(0.0, 0.05, (200, 6))
    change = np.abs(scene.distances_batch(q1) - scene.distances_batch(q2))
    bound = np.abs(q1 - q2) @ scene.lever_arms.T
    assert np.all(change <= bound + 1e-9)
    assert np.median(change / bound) > 0.05  # a bound, but not a vacuous one


def test_stream_period_must_divide_the_step(scene):
    with pytest.raises(ValueError, match="divide"):
        CollisionConstraint(scene, 0.01, t_step_s=0.024, stream_period_s=0.005)
    with pytest.raises(ValueError, match="t_step_s"):
        CollisionConstraint(scene, 0.01, stream_period_s=0.001)
