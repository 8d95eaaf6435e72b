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


def test_a_dip_between_two_safe_waypoints_is_rejected(robot):
    """Two waypoints at the same configuration with opposite joint-0 speeds: the executor's
    interpolant swings the gripper ~11 mm sideways and back within the 24 ms step. A box placed
    12 mm beside the gripper (in the swing's direction) is clear at both waypoints but not on
    the 1 ms setpoint stream: the stream check rejects it, naming the instant and pair; the
    waypoint-only check does not see it."""
    from scipy.optimize import brentq

    from gompst.constraints.collision import CollisionConstraint
    from gompst.robot.collision import Box, CollisionModel
    from gompst.robot.interpolation import stream_of

    dt, margin = 0.024, 0.01
    q_a = robot.home_q.copy()
    q = np.stack([q_a, q_a])
    qd = np.zeros((2, 6))
    qd[0, 0], qd[1, 0] = 3.0, -3.0
    qdd = np.zeros((2, 6))
    _, stream, _, _ = stream_of(dt, q, qd, qdd, 0.001)
    mid = stream[12]
    p_a, p_mid = robot.tool_pose(q_a).translation, robot.tool_pose(mid).translation
    swing = np.linalg.norm(p_mid - p_a)
    assert swing > 0.010
    u = (p_mid - p_a) / swing
    yaw = float(np.arctan2(u[1], u[0]))

    def model_at(offset):
        centre = p_a + u * offset
        return CollisionModel.build(robot, None, [Box("post", centre, [0.04, 0.04, 0.3], yaw)])

    def waypoint_clearance(offset):
        return model_at(offset).distances(q_a).min() - 0.012

    offset = brentq(waypoint_clearance, 0.02, 0.3, xtol=1e-6)
    coll = CollisionConstraint(model_at(offset), margin, 3, t_step_s=dt)
    at_waypoints = check_feasibility(
        q, qd, qdd, dt, q_min=robot.q_min, q_max=robot.q_max, qd_max=robot.qd_max,
        qdd_max=robot.qdd_max, qddd_max=robot.qddd_max, start_q=q_a, goal_q=q_a,
        collision=coll, margin_m=margin,
    )  # fmt: skip
    assert at_waypoints.violations["collision"] == 0.0
    assert at_waypoints.clearance.distance_m == pytest.approx(0.012, abs=1e-5)
    on_stream = check_feasibility(
        q, qd, qdd, dt, q_min=robot.q_min, q_max=robot.q_max, qd_max=robot.qd_max,
        qdd_max=robot.qdd_max, qddd_max=robot.qddd_max, start_q=q_a, goal_q=q_a,
        collision=coll, margin_m=margin, stream_period_s=0.001,
    )  # fmt: skip
    assert not on_stream.feasible
    assert on_stream.violations["collision"] > 0.003
    c = on_stream.clearance
    assert 0.0 < c.time_s < dt
    assert c.period_s == 0.001
    assert c.pair.endswith("|post")
    assert c.pair in on_stream.details["collision"]
    # the planner's stream rows see the same dip
    rows = CollisionConstraint(model_at(offset), margin, 3, t_step_s=dt, stream_period_s=0.001)
    cv = rows.values(q, qd, qdd)
    assert cv.worst_violation == pytest.approx(on_stream.violations["collision"], abs=1e-9)


class _FixedRows:
    """Three suction rows with their own bounds, whatever the trajectory."""

    name = "fixed_rows"

    def values(self, q, qd, qdd):
        from gompst.constraints.base import ConstraintValue

        return ConstraintValue(
            np.array([1.0, 5.0, 3.0]),
            np.array([0.0, 4.9, 0.5]),
            np.zeros((3, 1), dtype=int),
            np.zeros((3, 1, 18)),
        )


def test_the_reason_names_the_row_of_the_largest_excess_over_its_own_bound(robot, free_plan):
    """Excesses 1.0, 0.1 and 2.5: row 2 is the worst, not row 1 with the largest value."""
    traj, start, goal = free_plan
    arrays = (traj.q, traj.qd, traj.qdd)
    rep = _check(robot, arrays, start, goal, traj.t_step_s, suction=[_FixedRows()])
    assert not rep.feasible
    assert rep.violations["fixed_rows"] == pytest.approx(2.5)
    assert rep.details["fixed_rows"] == "row 2: 3 > 0.5"
