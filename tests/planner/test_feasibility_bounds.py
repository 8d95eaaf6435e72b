"""The feasibility check's bound arithmetic against closed forms, on synthetic trajectories
(no planner): both directions of every box limit, the degenerate one-waypoint trajectory, the
collision margin's default and non-finite input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gompst.planner.feasibility import Clearance, check_feasibility, measure_clearance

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


# ----------------------------------------------------- the report: details, reason, clearance


def _at_rest(n: int = 6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6))


def test_details_name_where_each_bound_is_exceeded():
    q, qd, qdd = _at_rest()
    q[4, 2] = 3.5  # position 0.5 over, at waypoint 4, joint 2 (dynamics broken too)
    report = _check(q, qd, qdd)
    assert not report.feasible
    assert report.violations["position"] == pytest.approx(0.5)
    assert report.details["position"] == "waypoint 4, joint 2"
    qdd = np.zeros((6, 6))
    qdd[3, 1] = -4.25  # acceleration 0.25 below −4 at waypoint 3, joint 1
    report = _check(*_at_rest()[:2], qdd)
    assert report.violations["acceleration"] == pytest.approx(0.25)
    assert report.details["acceleration"] == "waypoint 3, joint 1"
    # jerk: (q̈_3 − q̈_2)/dt = −425 rad/s³ is inside ±2000; make it exceed at step 2, joint 1
    report = _check(*_at_rest()[:2], qdd, dt=0.001)
    assert report.violations["jerk"] == pytest.approx(4.25 / 0.001 - 2000.0)
    assert report.details["jerk"] == "step 2, joint 1"
    assert "velocity" not in report.details  # only exceeded bounds get a detail


def test_reason_names_the_worst_ratio_its_tolerance_and_where():
    q, qd, qdd = _at_rest()
    q[2, 5] = 3.0 + 2e-6  # 2 × the position tolerance
    qdd[1, 0] = 4.0 + 5e-4  # 5 × the acceleration tolerance: the worst ratio
    loose = {"dynamics_q": 10.0, "dynamics_qd": 10.0}  # the bumps break the integration
    report = _check(q, qd, qdd, tolerances=loose)
    assert report.worst == "acceleration"
    assert report.worst_violation == pytest.approx(5e-4)
    assert report.reason == (
        "acceleration violated by 0.0005 (tolerance 0.0001) (waypoint 1, joint 0)"
    )
    relaxed = _check(q, qd, qdd, tolerances={**loose, "acceleration": 1e-3})
    assert relaxed.tolerances["acceleration"] == 1e-3
    assert relaxed.worst == "position"
    assert _check(*_at_rest()).reason == ""


class _FakeCollision:
    """``all_distances`` of a clearance that is known in closed form: the distance of pair 0
    is 0.1 − q_0 (m) and of pair 1 is 0.2 + q_1; its calls are recorded."""

    pair_names = ("wrist|box", "forearm|shelf")

    def __init__(self):
        self.calls = []

    def all_distances(self, q):
        self.calls.append(np.array(q))
        return np.column_stack([0.1 - q[:, 0], 0.2 + q[:, 1]])


def test_collision_margin_reports_the_closest_instant_and_pair():
    q, qd, qdd = _at_rest(5)
    q[:, 0] = [0.0, 0.02, 0.095, 0.03, 0.0]  # pair 0 comes to 5 mm at waypoint 2
    fake = _FakeCollision()
    report = _check(q, qd, qdd, collision=fake, margin_m=0.01, tolerances={"dynamics_q": 1.0})
    assert report.violations["collision"] == pytest.approx(0.005)
    assert report.clearance == Clearance(
        pytest.approx(0.005), pytest.approx(0.02), "wrist|box", 2, None
    )
    assert report.details["collision"] == (
        "t = 0.020 s (waypoint 2): wrist|box at 0.0050 m (margin 0.01 m)"
    )
    np.testing.assert_array_equal(fake.calls[0], q)
    clear = _check(q, qd, qdd, collision=fake, margin_m=0.001, tolerances={"dynamics_q": 1.0})
    assert clear.violations["collision"] == 0.0
    assert "collision" not in clear.details
    assert clear.clearance.distance_m == pytest.approx(0.005)


def test_clearance_on_the_setpoint_stream_uses_its_own_samples():
    from gompst.robot.interpolation import stream_of

    q = np.zeros((4, 6))
    qd = np.zeros((4, 6))
    qdd = np.zeros((4, 6))
    q[:, 1] = [0.0, -0.1, -0.15, -0.1]
    fake = _FakeCollision()
    c = measure_clearance(fake, q, qd, qdd, 0.01, stream_period_s=0.002)
    times, configs, _, _ = stream_of(0.01, q, qd, qdd, 0.002)
    np.testing.assert_array_equal(fake.calls[-1], configs)
    d = np.column_stack([0.1 - configs[:, 0], 0.2 + configs[:, 1]])
    k, p = np.unravel_index(np.argmin(d), d.shape)
    assert c == Clearance(float(d[k, p]), float(times[k]), fake.pair_names[p], int(k), 0.002)
    assert c.describe().startswith(f"t = {times[k]:.3f} s (setpoint {k}): ")
    assert measure_clearance(fake, q, qd, qdd, 0.01).describe() == (
        "t = 0.020 s (waypoint 2): forearm|shelf"
    )


def test_no_pairs_means_no_clearance():
    class NoPairs:
        pair_names = ()

        def all_distances(self, q):
            return np.zeros((q.shape[0], 0))

    q, qd, qdd = _at_rest(3)
    assert measure_clearance(NoPairs(), q, qd, qdd, 0.01) is None
    report = _check(q, qd, qdd, collision=NoPairs(), margin_m=0.01)
    assert "collision" not in report.violations
    assert report.clearance is None
    assert report.feasible


def test_a_zero_tolerance_makes_any_violation_the_worst():
    q, qd, qdd = _at_rest()
    q[2, 0] = 3.0 + 1e-9  # tiny, but its tolerance is 0
    qdd[1, 0] = 4.0 + 5e-5  # inside its tolerance
    report = _check(q, qd, qdd, tolerances={"position": 0.0, "dynamics_q": 1.0})
    assert report.worst == "position"
    assert not report.feasible
    exact = _check(*_at_rest(), tolerances={"position": 0.0})
    assert exact.feasible


def test_non_finite_report_is_false_with_a_zero_tolerance():
    q, qd, qdd = _at_rest()
    qd[2, 1] = np.inf
    report = _check(q, qd, qdd)
    assert report.feasible is False
    assert report.tolerances["finite"] == 0.0
    assert report.violations == {"finite": math.inf}


def test_a_small_jerk_excess_is_located_and_no_collision_model_means_no_clearance():
    q, qd, qdd = _at_rest()
    qdd[3:, 4] = 2000.5 * 0.01  # one step of (2000.5 rad/s³ · 10 ms): 0.5 rad/s³ over the limit
    report = _check(q, qd, qdd, tolerances={"dynamics_q": 10.0, "dynamics_qd": 10.0, "goal": 10.0})
    assert report.violations["jerk"] == pytest.approx(0.5)
    assert report.details["jerk"] == "step 2, joint 4"
    assert report.clearance is None
    assert "collision" not in report.violations


class _FakeSuction:
    """A suction constraint with known rows: value 0.2·(t + 1) against an upper of 0.5, so rows
    2.. violate and row N−1 is the worst; records the arrays it is given."""

    name = "fake_suction"

    def __init__(self, labels: bool):
        self.labels = labels
        self.seen = []

    def values(self, q, qd, qdd):
        from types import SimpleNamespace

        self.seen.append((q, qd, qdd))
        n = q.shape[0]
        value = 0.2 * (np.arange(n) + 1.0)
        upper = np.full(n, 0.5)
        return SimpleNamespace(
            value=value,
            upper=upper,
            worst_violation=float(np.max(value - upper)),
            labels=tuple(f"fake row {t}" for t in range(n)) if self.labels else (),
        )


@pytest.mark.parametrize("labels", [True, False])
def test_suction_rows_are_evaluated_on_the_trajectory_and_located(labels):
    q, qd, qdd = _at_rest(5)
    qdd[:, 0] = 0.25  # each array distinct, so the constraint must get all three as given
    qd[:, 0] = 0.5
    fake = _FakeSuction(labels)
    report = _check(
        q,
        qd,
        qdd,
        suction=[fake],
        tolerances={"dynamics_q": 10.0, "dynamics_qd": 10.0, "start": 10.0, "goal": 10.0},
    )
    ((seen_q, seen_qd, seen_qdd),) = fake.seen
    np.testing.assert_array_equal(seen_q, q)
    np.testing.assert_array_equal(seen_qd, qd)
    np.testing.assert_array_equal(seen_qdd, qdd)
    assert report.violations["fake_suction"] == pytest.approx(0.5)
    assert report.tolerances["fake_suction"] == 1e-3  # the suction family's default
    where = "fake row 4" if labels else "row 4"
    assert report.details["fake_suction"] == f"{where}: 1 > 0.5"
    assert report.worst == "fake_suction"
    assert not report.feasible


def test_rows_within_their_bound_get_no_detail():
    class Inside(_FakeSuction):
        def values(self, q, qd, qdd):
            v = super().values(q, qd, qdd)
            v.value = v.value * 0.0
            v.worst_violation = 0.0
            return v

    q, qd, qdd = _at_rest(5)
    report = _check(q, qd, qdd, suction=[Inside(labels=True)])
    assert report.violations["fake_suction"] == 0.0
    assert "fake_suction" not in report.details
    assert report.feasible


def test_a_zero_tolerance_without_violation_never_becomes_the_worst():
    q, qd, qdd = _at_rest()
    qdd[1, 0] = 4.0 + 5e-4  # an acceleration violation of ratio 5
    loose = {"dynamics_q": 10.0, "dynamics_qd": 10.0, "position": 0.0}
    report = _check(q, qd, qdd, tolerances=loose)
    assert report.worst == "acceleration"
    # feasible, with violations inside their tolerances: the worst is the largest ratio, not
    # a check whose tolerance is 0 and whose violation is 0
    qdd[1, 0] = 4.0 + 5e-5
    report = _check(q, qd, qdd, tolerances=loose)
    assert report.feasible
    assert report.worst in ("acceleration", "dynamics_q", "dynamics_qd")
    assert report.worst_violation > 0.0


def test_the_clearances_time_is_the_waypoints():
    q, qd, qdd = _at_rest(10)
    q[:, 0] = np.linspace(0.0, 0.09, 10)  # pair 0 closest at the last waypoint (t = 0.09 s)
    c = measure_clearance(_FakeCollision(), q, qd, qdd, 0.01)
    assert (c.sample, c.pair) == (9, "wrist|box")
    assert c.time_s == pytest.approx(0.09)
