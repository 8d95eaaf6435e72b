"""The independent feasibility check: catches each kind of violation on the trajectory itself."""

from __future__ import annotations

import numpy as np
import pytest

from gompst.planner import PlanRequest, plan
from gompst.planner.feasibility import check_feasibility


@pytest.fixture(scope="module")
def free_plan(robot, planner_settings, joint_problem, qp_cache):
    start = robot.home_q + np.array([-0.6, 0.2, -0.3, 0.4, 0.1, -0.5])
    goal = robot.home_q + np.array([0.7, -0.2, 0.3, -0.3, -0.2, 0.6])
    res = plan(PlanRequest(joint_problem(start, goal)), robot, planner_settings, cache=qp_cache)
    assert res.feasible
    return res.trajectory, start, goal


def _check(robot, traj_arrays, start, goal, dt, **kw):
    q, qd, qdd = traj_arrays
    return check_feasibility(
        q,
        qd,
        qdd,
        dt,
        q_min=robot.q_min,
        q_max=robot.q_max,
        qd_max=robot.qd_max,
        qdd_max=robot.qdd_max,
        qddd_max=robot.qddd_max,
        start_q=start,
        goal_q=goal,
        **kw,
    )


def test_planned_trajectory_passes(robot, free_plan):
    traj, start, goal = free_plan
    rep = _check(robot, (traj.q, traj.qd, traj.qdd), start, goal, traj.t_step_s)
    assert rep.feasible, rep.reason
    assert rep.reason == ""
    assert set(rep.violations) >= {"dynamics_q", "velocity", "jerk", "start", "goal"}


@pytest.mark.parametrize(
    ("name", "mutate"),
    [
        ("dynamics_q", lambda q, qd, qdd: q.__setitem__((10, 2), q[10, 2] + 1e-3)),
        ("velocity", lambda q, qd, qdd: qd.__setitem__((12, 0), 4.0)),
        ("acceleration", lambda q, qd, qdd: qdd.__setitem__((12, 1), 9.5)),
        ("jerk", lambda q, qd, qdd: qdd.__setitem__((12, 3), qdd[12, 3] + 5.0)),
        ("start", lambda q, qd, qdd: qd.__setitem__((0, 0), 1e-2)),
        ("goal", lambda q, qd, qdd: q.__setitem__((-1, 5), q[-1, 5] + 1e-3)),
        ("position", lambda q, qd, qdd: q.__setitem__((5, 2), 10.0)),
    ],
)
def test_each_violation_is_caught_and_named(robot, free_plan, name, mutate):
    traj, start, goal = free_plan
    arrays = (traj.q.copy(), traj.qd.copy(), traj.qdd.copy())
    mutate(*arrays)
    rep = _check(robot, arrays, start, goal, traj.t_step_s)
    assert not rep.feasible
    assert rep.violations[name] > rep.tolerances[name]
    # The reason names the check with the largest violation/tolerance ratio, with its figure.
    ratios = {k: v / rep.tolerances[k] for k, v in rep.violations.items()}
    worst = max(ratios, key=ratios.get)
    assert rep.worst == worst
    assert rep.reason.startswith(f"{worst} violated by {rep.violations[worst]:.3g} ")


@pytest.mark.parametrize(
    ("name", "index", "array"),
    [
        ("dynamics_qd", (9, 1), "qd"),
        ("start", (0, 4), "qd"),
        ("start", (0, 2), "qdd"),
        ("start", (0, 1), "q"),
        ("goal", (-1, 2), "qd"),
        ("goal", (-1, 3), "qdd"),
    ],
)
def test_every_residual_of_a_check_counts(robot, free_plan, name, index, array):
    """Each component of the dynamics and boundary residuals is in its check: a perturbation δ
    planted in one of them is measured as (at least) δ, from the closed form of the residual."""
    traj, start, goal = free_plan
    arrays = {"q": traj.q.copy(), "qd": traj.qd.copy(), "qdd": traj.qdd.copy()}
    delta = 3e-3
    arrays[array][index] += delta
    rep = _check(robot, (arrays["q"], arrays["qd"], arrays["qdd"]), start, goal, traj.t_step_s)
    assert not rep.feasible
    # qd[k] enters res_qd[k-1] with +δ (and res_qd[k] with −δ); a boundary value enters once.
    assert rep.violations[name] == pytest.approx(delta, abs=1e-6)


def test_nan_is_infeasible(robot, free_plan):
    traj, start, goal = free_plan
    q = traj.q.copy()
    q[3, 3] = np.nan
    rep = _check(robot, (q, traj.qd, traj.qdd), start, goal, traj.t_step_s)
    assert not rep.feasible
    assert rep.worst == "finite"


class _FakeSuction:
    """A constraint whose value is the joint-0 speed: |q̇_0| ≤ bound."""

    name = "fake_suction"

    def __init__(self, bound):
        self.bound = bound

    def values(self, q, qd, qdd):
        from gompst.constraints.base import ConstraintValue

        n = q.shape[0]
        return ConstraintValue(
            np.abs(qd[:, 0]),
            np.full(n, self.bound),
            np.arange(n)[:, None],
            np.zeros((n, 1, 18)),
        )


class _FakeCollision:
    pair_names = ("tool|wall",)

    def __init__(self, offset):
        self.offset = offset

    def all_distances(self, q):
        return (q[:, :1] - self.offset).astype(float)


def test_suction_and_collision_are_reevaluated(robot, free_plan):
    traj, start, goal = free_plan
    peak = float(np.abs(traj.qd[:, 0]).max())
    arrays = (traj.q, traj.qd, traj.qdd)
    ok = _check(robot, arrays, start, goal, traj.t_step_s, suction=[_FakeSuction(peak + 0.01)])
    assert ok.feasible
    bad = _check(robot, arrays, start, goal, traj.t_step_s, suction=[_FakeSuction(peak - 0.1)])
    assert not bad.feasible
    assert bad.worst == "fake_suction"
    assert bad.violations["fake_suction"] == pytest.approx(0.1, abs=1e-9)
    lowest = float(traj.q[:, 0].min())
    coll = _FakeCollision(lowest - 0.005)  # min distance 5 mm < margin 10 mm
    rep = _check(robot, arrays, start, goal, traj.t_step_s, collision=coll, margin_m=0.01)
    assert not rep.feasible
    assert rep.worst == "collision"
    assert rep.violations["collision"] == pytest.approx(0.005, abs=1e-9)
    assert "tool|wall" in rep.reason
