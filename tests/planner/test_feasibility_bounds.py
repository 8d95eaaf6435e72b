"""The feasibility check's bound arithmetic against closed forms, on synthetic trajectories
(no planner): both directions of every box limit, the degenerate one-waypoint trajectory, the
collision margin's default and non-finite input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gompst.planner.feasibility import check_feasibility

LIMIT = np.full(6, 2.0)


def _check(q, qd, qdd, dt=0.01, **kw):
    return check_feasibility(
        q,
        qd,
        qdd,
        dt,
        q_min=-3.0 * np.ones(6),
        q_max=3.0 * np.ones(6),
        qd_max=LIMIT,
        qdd_max=2.0 * LIMIT,
        qddd_max=1000.0 * LIMIT,
        start_q=q[0],
        goal_q=q[-1],
        **kw,
    )


def _constant_velocity(v: np.ndarray, n: int = 11, dt: float = 0.01):
    """An exactly integrated constant-velocity trajectory (no dynamics residual). Its boundary
    velocity is ``v``, not zero, so the start and goal checks fail; the tests look at others."""
    t = dt * np.arange(n)
    q = np.outer(t, v)
    qd = np.tile(v, (n, 1))
    return q, qd, np.zeros_like(q)


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("joint", [0, 3, 5])
def test_velocity_limit_in_both_directions(sign, joint):
    v = np.zeros(6)
    v[joint] = sign * 2.5  # 0.5 rad/s beyond the 2.0 limit, in either direction
    q, qd, qdd = _constant_velocity(v)
    rep = _check(q, qd, qdd)
    assert rep.violations["velocity"] == pytest.approx(0.5)
    assert rep.details["velocity"].endswith(f"joint {joint}")
    v[joint] = sign * 1.999  # inside: no violation, whichever the sign
    rep = _check(*_constant_velocity(v))
    assert rep.violations["velocity"] == 0.0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_position_limit_in_both_directions(sign):
    q = np.zeros((3, 6))
    q[1, 2] = sign * 3.25
    rep = _check(q, np.zeros_like(q), np.zeros_like(q))
    assert rep.violations["position"] == pytest.approx(0.25)
    assert rep.details["position"] == "waypoint 1, joint 2"


def test_one_waypoint_at_rest_is_feasible():
    """A trajectory of a single waypoint has no step: no dynamics, jerk or limit excess."""
    q = np.zeros((1, 6))
    rep = _check(q, q.copy(), q.copy())
    assert rep.feasible, rep.reason
    assert all(v == 0.0 for v in rep.violations.values())


class _Distances:
    """A collision model with fixed distances (N, 2) to two named pairs."""

    pair_names = ("gripper-wall", "block-table")

    def __init__(self, d):
        self.d = np.asarray(d, dtype=float)

    def all_distances(self, q):
        return np.tile(self.d, (q.shape[0], 1))


def test_collision_margin_defaults_to_contact():
    q = np.zeros((4, 6))
    clear = _Distances([0.004, 0.5])
    rep = _check(q, q.copy(), q.copy(), collision=clear)
    assert rep.violations["collision"] == 0.0  # 4 mm clear of contact: fine without a margin
    rep = _check(q, q.copy(), q.copy(), collision=clear, margin_m=0.01)
    assert rep.violations["collision"] == pytest.approx(0.006)
    assert "gripper-wall at 0.0040 m" in rep.details["collision"]
    rep = _check(q, q.copy(), q.copy(), collision=_Distances([-0.002, 0.5]))
    assert rep.violations["collision"] == pytest.approx(0.002)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_is_an_infinite_violation(bad):
    q, qd, qdd = _constant_velocity(np.full(6, 0.1))
    qdd[4, 1] = bad
    rep = _check(q, qd, qdd)
    assert not rep.feasible
    assert rep.worst == "finite"
    assert rep.violations["finite"] == math.inf
    assert rep.reason.startswith("finite violated by inf")
