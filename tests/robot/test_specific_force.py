"""Specific force s = R_toolᵀ(a_tool − g) and its Jacobians."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from gompst.robot.specific_force import specific_force, specific_force_jacobian

G = 9.81


def _random_states(rng: np.random.Generator, n: int):
    q = rng.uniform(-np.pi, np.pi, (n, 6))
    qd = rng.uniform(-3.0, 3.0, (n, 6))
    qdd = rng.uniform(-10.0, 10.0, (n, 6))
    return q, qd, qdd


def _fd_jacobian(robot, q, qd, qdd, which: int, h: float = 1e-6) -> np.ndarray:
    out = np.empty((q.shape[0], 3, 6))
    for j in range(6):
        plus = [q.copy(), qd.copy(), qdd.copy()]
        minus = [q.copy(), qd.copy(), qdd.copy()]
        plus[which][:, j] += h
        minus[which][:, j] -= h
        out[:, :, j] = (specific_force(robot, *plus) - specific_force(robot, *minus)) / (2 * h)
    return out


def test_jacobian_matches_finite_differences(robot):
    rng = np.random.default_rng(1234)
    q, qd, qdd = _random_states(rng, 200)
    jac = specific_force_jacobian(robot, q, qd, qdd)
    np.testing.assert_allclose(jac.s, specific_force(robot, q, qd, qdd), atol=1e-12)
    for which, analytic in enumerate((jac.d_q, jac.d_qd, jac.d_qdd)):
        fd = _fd_jacobian(robot, q, qd, qdd, which)
        num = np.linalg.norm(analytic - fd, axis=(1, 2))
        den = np.maximum(np.linalg.norm(fd, axis=(1, 2)), 1e-3)
        assert np.max(num / den) <= 1e-5, (which, np.max(num / den))


def test_matches_second_differences_of_fk_positions(robot):
    """Independent check: a_tool from central second differences of FK positions."""
    rng = np.random.default_rng(7)
    q0 = robot.home_q + rng.uniform(-0.5, 0.5, 6)
    amp = rng.uniform(0.2, 0.6, 6)
    omega = rng.uniform(3.0, 6.0, 6)
    phase = rng.uniform(0, 2 * np.pi, 6)

    def traj(t):
        t = np.atleast_1d(t)[:, None]
        arg = omega * t + phase
        return (
            q0 + amp * np.sin(arg),
            amp * omega * np.cos(arg),
            -amp * omega**2 * np.sin(arg),
        )

    times = np.linspace(0.0, 2.0, 41)
    h = 1e-4
    data = robot.new_data()
    q, qd, qdd = traj(times)
    s = specific_force(robot, q, qd, qdd)
    g = np.array([0.0, 0.0, -G])
    for k, t in enumerate(times):
        pos = [robot.tool_pose(traj(t + d)[0][0], data).translation for d in (-h, 0.0, h)]
        accel = (pos[0] - 2 * pos[1] + pos[2]) / h**2
        rot = robot.tool_pose(q[k], data).rotation
        np.testing.assert_allclose(s[k], rot.T @ (accel - g), atol=2e-3)
    # The trajectory is dynamic enough for the check to mean something.
    assert np.max(np.linalg.norm(s, axis=1)) > 2 * G


def test_rest_top_down_reads_minus_g_along_tool_z(robot):
    q = robot.home_q
    assert robot.tool_pose(q).rotation[2, 2] == pytest.approx(-1.0, abs=1e-6)
    zeros = np.zeros(6)
    np.testing.assert_allclose(specific_force(robot, q, zeros, zeros), [0, 0, -G], atol=1e-4)


def test_rest_side_grasp_has_no_normal_component(robot):
    q = robot.home_q.copy()
    q[4] = 0.0  # wrist 2 turned: suction axis horizontal
    rot = robot.tool_pose(q).rotation
    assert abs(rot[2, 2]) < 1e-5
    zeros = np.zeros(6)
    s = specific_force(robot, q, zeros, zeros)
    assert abs(s[2]) < 1e-4
    assert np.linalg.norm(s) == pytest.approx(G, abs=1e-9)
    # At rest s points along world +z: s = Rᵀ (0, 0, g).
    np.testing.assert_allclose(rot @ s, [0, 0, G], atol=1e-9)


def test_rest_random_poses_magnitude_g_and_zero_velocity_jacobian(robot):
    rng = np.random.default_rng(99)
    q = rng.uniform(-np.pi, np.pi, (50, 6))
    zeros = np.zeros_like(q)
    jac = specific_force_jacobian(robot, q, zeros, zeros)
    np.testing.assert_allclose(np.linalg.norm(jac.s, axis=1), G, atol=1e-9)
    # Centripetal/Coriolis terms are quadratic in qd: no first-order effect at rest.
    np.testing.assert_allclose(jac.d_qd, 0.0, atol=1e-12)


def test_single_waypoint_shapes_and_agreement(robot):
    rng = np.random.default_rng(5)
    q, qd, qdd = _random_states(rng, 3)
    batch = specific_force_jacobian(robot, q, qd, qdd)
    one = specific_force_jacobian(robot, q[1], qd[1], qdd[1])
    assert one.s.shape == (3,)
    assert one.d_q.shape == (3, 6)
    assert one.d_qd.shape == (3, 6)
    assert one.d_qdd.shape == (3, 6)
    np.testing.assert_allclose(one.d_q, batch.d_q[1])
    assert specific_force(robot, q[1], qd[1], qdd[1]).shape == (3,)


@pytest.mark.parametrize(
    "shapes",
    [((5, 6), (5, 6), (4, 6)), ((5, 5), (5, 5), (5, 5)), ((6,), (1, 6), (1, 6))],
)
def test_bad_shapes_raise(robot, shapes):
    arrays = [np.zeros(s) for s in shapes]
    with pytest.raises(ValueError, match="specific force"):
        specific_force_jacobian(robot, *arrays)


def test_non_finite_raises(robot):
    q = np.zeros((2, 6))
    q[1, 3] = np.nan
    with pytest.raises(ValueError, match="'q'"):
        specific_force(robot, q, np.zeros((2, 6)), np.zeros((2, 6)))


@pytest.mark.parametrize("function", [specific_force, specific_force_jacobian])
@pytest.mark.parametrize("bad", [0, 1, 2])
def test_errors_name_the_offending_argument(robot, function, bad):
    """The message names which of q, qd, qdd is wrong and what was expected, for a wrong width
    and for a non-finite entry: a caller with three arrays of the same shape must not have to
    guess."""
    names = ("q", "qd", "qdd")
    wide = [np.zeros((4, 6)) for _ in names]
    wide[bad] = np.zeros((4, 7))
    with pytest.raises(ValueError, match=rf"^specific force: '{names[bad]}' must have shape") as e:
        function(robot, *wide)
    assert "(N, 6) or (6,), got (4, 7)" in str(e.value)
    flat = [np.zeros(6) for _ in names]
    flat[bad] = np.zeros((2, 3, 6))
    with pytest.raises(ValueError, match=rf"'{names[bad]}' must have shape .* got \(2, 3, 6\)"):
        function(robot, *flat)
    finite = [np.zeros((4, 6)) for _ in names]
    finite[bad][2, 1] = np.inf
    with pytest.raises(ValueError, match=rf"^specific force: '{names[bad]}' contains non-finite"):
        function(robot, *finite)


@pytest.mark.parametrize("function", [specific_force, specific_force_jacobian])
def test_mixed_shapes_are_reported_together(robot, function):
    with pytest.raises(ValueError, match=r"same shape, got \[\(5, 6\), \(5, 6\), \(4, 6\)\]"):
        function(robot, np.zeros((5, 6)), np.zeros((5, 6)), np.zeros((4, 6)))
    with pytest.raises(ValueError, match=r"same shape, got \[\(1, 6\), \(1, 6\), \(1, 6\)\]"):
        function(robot, np.zeros(6), np.zeros((1, 6)), np.zeros((1, 6)))


def test_a_given_data_object_is_the_one_used(robot):
    """``data`` is the caller's per-run scratch (pinocchio's model/data split): the functions
    must compute in it, not in a fresh one, so a caller reusing one Data sees its kinematics
    updated to the last waypoint."""
    rng = np.random.default_rng(11)
    q, qd, qdd = _random_states(rng, 3)
    for function in (specific_force, specific_force_jacobian):
        data = robot.new_data()
        function(robot, q, qd, qdd, data=data)
        fresh = robot.new_data()
        pin.forwardKinematics(robot.model, fresh, q[-1], qd[-1], qdd[-1])
        np.testing.assert_allclose(data.oMi[6].translation, fresh.oMi[6].translation)
        np.testing.assert_allclose(data.v[6].vector, fresh.v[6].vector)
