"""QP assembly (DPP, caching, dynamics), warm-start interpolation and the horizon search."""

from __future__ import annotations

import numpy as np
import pytest

from gompst.planner import PlanRequest, plan
from gompst.planner.horizon import (
    failure_start,
    interpolate_warm_start,
    ruckig_time_optimal,
    search_horizon,
)
from gompst.planner.qp import GroupStructure, LinearLimits, QPCache, QPStructure, TransportQP
from gompst.planner.sqp import default_trust_scale, hopeless_rate, run_sqp


def _limits(robot, dt=0.024):
    return LinearLimits(robot.q_min, robot.q_max, robot.qd_max, robot.qdd_max, robot.qddd_max, dt)


def test_qp_is_dpp_and_cached_by_structure():
    idx = np.maximum(np.arange(20)[:, None] - 2 + np.arange(3)[None, :], 0)
    s1 = QPStructure(20, (GroupStructure("g", idx, tuple(range(18))),))
    s2 = QPStructure(20, (GroupStructure("g", idx.copy(), tuple(range(18))),))
    s3 = QPStructure(20, (GroupStructure("g", np.minimum(idx + 1, 19), tuple(range(18))),))
    cache = QPCache()
    a = cache.get(s1)
    assert a.problem.is_dpp()
    assert cache.get(s2) is a  # equal structure → the same compiled problem
    assert cache.get(s3) is not a  # a different window index is a different structure
    assert cache.compiles == 2


def test_qp_solution_obeys_dynamics_limits_and_tail(robot):
    qp = TransportQP(QPStructure(32, ()))
    lim = _limits(robot)
    q0 = robot.home_q.copy()
    q1 = q0 + np.array([0.5, -0.3, 0.2, 0.1, -0.4, 0.6])
    qp.set_problem(lim, q0, q1, horizon=28)
    x_ref = np.zeros((32, 18))
    qp.set_iterate(x_ref, np.full((32, 18), 1e3), 1.0, [])
    sol = qp.solve()
    assert sol.ok, sol.status
    x = sol.x
    dt = lim.dt_s
    q, qd, qdd = x[:, :6], x[:, 6:12], x[:, 12:]
    np.testing.assert_allclose(q[1:], q[:-1] + qd[:-1] * dt + 0.5 * qdd[:-1] * dt**2, atol=1e-7)
    np.testing.assert_allclose(qd[1:], qd[:-1] + qdd[:-1] * dt, atol=1e-7)
    np.testing.assert_allclose(q[28:], np.tile(q1, (4, 1)), atol=1e-7)  # pinned tail
    np.testing.assert_allclose(x[28:, 6:], 0.0, atol=1e-7)
    np.testing.assert_allclose(x[0], np.concatenate([q0, np.zeros(12)]), atol=1e-7)
    assert np.all(np.abs(qd) <= robot.qd_max + 1e-6)
    assert np.all(np.abs(np.diff(qdd, axis=0)) <= robot.qddd_max * dt + 1e-6)
    # a horizon too short for the limits is proven infeasible by the QP itself
    qp.set_problem(lim, q0, q1, horizon=5)
    qp.set_iterate(x_ref, np.full((32, 18), 1e3), 1.0, [])
    assert "infeasible" in qp.solve().status


def test_interpolate_warm_start_rescales_time():
    rng = np.random.default_rng(3)
    n_old, h_old, h_new, n = 40, 30, 20, 32
    x = np.zeros((n_old, 18))
    x[: h_old + 1] = rng.normal(size=(h_old + 1, 18))
    x[h_old + 1 :] = x[h_old]
    out = interpolate_warm_start(x, h_old, h_new, n)
    assert out.shape == (n, 18)
    np.testing.assert_allclose(out[0, :6], x[0, :6])
    np.testing.assert_allclose(out[h_new, :6], x[h_old, :6])
    k = h_old / h_new
    np.testing.assert_allclose(out[0, 6:12], x[0, 6:12] * k)
    np.testing.assert_allclose(out[0, 12:], x[0, 12:] * k * k)
    np.testing.assert_allclose(out[h_new:, 6:], 0.0)
    np.testing.assert_allclose(out[h_new:, :6], np.tile(x[h_old, :6], (n - h_new, 1)))


class _Oracle:
    """A monotone fake SQP: feasible iff H ≥ threshold; linear-infeasible below ``linear``."""

    def __init__(self, threshold, linear):
        self.threshold, self.linear, self.calls = threshold, linear, []

    def __call__(self, h, warm_x, warm_h):
        self.calls.append(h)
        ok = h >= self.threshold
        status = "feasible" if ok else ("linear_infeasible" if h < self.linear else "infeasible")
        return type("R", (), {"feasible": ok, "status": status, "x": np.zeros((1, 18))})()


@pytest.mark.parametrize("seed", range(20))
def test_search_finds_the_smallest_feasible_horizon(seed):
    rng = np.random.default_rng(seed)
    linear = int(rng.integers(5, 60))
    threshold = linear + int(rng.integers(0, 40))
    h0 = int(rng.integers(1, 120))
    oracle = _Oracle(threshold, linear)
    res = search_horizon(oracle, h0, h_max=400)
    assert res.horizon == threshold
    # a horizon is solved at most twice (a cold failure is retried once, warm)
    assert max(oracle.calls.count(h) for h in oracle.calls) <= 2
    assert all(s == ("feasible" if h >= threshold else s) for h, s in res.tried.items())
    # bounded work: bracketing is geometric, then bisection
    assert len(oracle.calls) <= 2 * np.log2(400) + abs(h0 - linear) + 4


def test_search_reports_none_when_nothing_fits():
    oracle = _Oracle(threshold=1000, linear=0)
    res = search_horizon(oracle, 10, h_max=50)
    assert res.horizon is None
    assert max(oracle.calls) == 50


@pytest.mark.parametrize("seed", range(6))
def test_jgomp_matches_ruckig_time_optimal_motion(
    robot, planner_settings, joint_problem, qp_cache, seed
):
    """Free space: J-GOMP's motion time is within one t_step of Ruckig's time-optimal motion."""
    rng = np.random.default_rng(100 + seed)
    start = robot.home_q + rng.uniform(-1.2, 1.2, 6)
    goal = robot.home_q + rng.uniform(-1.2, 1.2, 6)
    request = PlanRequest(joint_problem(start, goal), "jgomp")
    res = plan(request, robot, planner_settings, cache=qp_cache)
    assert res.feasible, res.reason
    t_r = ruckig_time_optimal(start, goal, robot.qd_max, robot.qdd_max, robot.qddd_max)
    dt = res.trajectory.t_step_s
    assert abs(res.motion_time_s - t_r) <= dt + 1e-9
    # and H − 1 was tried and proven infeasible: it is the smallest horizon
    assert res.tried_horizons[res.horizon - 1] != "feasible"
    assert res.report.feasible


def test_cold_failure_just_below_the_answer_is_retried_warm():
    """A horizon that fails only from a cold start (a local minimum) is found by the retry."""
    calls = []

    def solve_at(h, warm_x, warm_h):
        calls.append((h, warm_x is not None))
        ok = h >= 30 or (h >= 27 and warm_x is not None)
        status = "feasible" if ok else "infeasible"
        return type("R", (), {"feasible": ok, "status": status, "x": np.zeros((1, 18))})()

    res = search_horizon(solve_at, 27, h_max=200)
    assert res.horizon == 27
    assert (27, False) in calls  # tried cold first, failed
    assert (27, True) in calls  # retried warm, succeeded
    assert res.tried[26] == "infeasible"


@pytest.mark.parametrize("seed", range(10))
def test_gallop_descent_finds_the_answer_with_fewer_solves(seed):
    """From a feasible start far above the answer, galloping down (1, 2, 4, … steps) finds the
    same smallest horizon as stepping down by one, in fewer solves."""
    rng = np.random.default_rng(300 + seed)
    linear = int(rng.integers(5, 40))
    threshold = linear + int(rng.integers(0, 10))
    h0 = threshold + int(rng.integers(12, 60))
    unit, gallop = _Oracle(threshold, linear), _Oracle(threshold, linear)
    res_unit = search_horizon(unit, h0, h_max=400, gallop=False)
    res_gallop = search_horizon(gallop, h0, h_max=400, gallop=True)
    assert res_unit.horizon == res_gallop.horizon == threshold
    assert len(gallop.calls) < len(unit.calls)
    assert len(gallop.calls) <= 2 * np.log2(h0 - threshold + 1) + 3


def test_warm_failure_just_below_the_answer_is_retried_cold():
    """With ``cold_retries``, a horizon that fails only warm-started (the path continued from the
    longer horizon is a local minimum) is retried cold, and the search continues below it."""
    calls = []

    def solve_at(h, warm_x, warm_h):
        calls.append((h, warm_x is not None))
        ok = h >= 40 or (h >= 35 and warm_x is None)
        status = "feasible" if ok else "infeasible"
        return type("R", (), {"feasible": ok, "status": status, "x": np.zeros((1, 18))})()

    res0 = search_horizon(solve_at, 40, h_max=200, h_floor=30)
    assert res0.horizon == 40  # without retries: stuck at the warm failure at 39
    calls.clear()
    res = search_horizon(solve_at, 40, h_max=200, h_floor=30, cold_retries=1)
    assert (39, True) in calls
    assert (39, False) in calls
    assert res.horizon < 40
    assert all(res.tried[h] == "feasible" for h in range(res.horizon, 41) if h in res.tried)


def test_linear_violation_measures_the_linear_constraints(robot):
    """``TransportQP.linear_violation`` is ~0 on a QP solution and grows with a perturbation of
    the dynamics, of a bound and of the pinned tail (in the perturbed quantity's units)."""
    qp = TransportQP(QPStructure(32, ()))
    lim = _limits(robot)
    q0 = robot.home_q.copy()
    q1 = q0 + np.array([0.5, -0.3, 0.2, 0.1, -0.4, 0.6])
    qp.set_problem(lim, q0, q1, horizon=28)
    qp.set_iterate(np.zeros((32, 18)), np.full((32, 18), 1e3), 1.0, [])
    x = qp.solve().x
    assert qp.linear_violation(x) < 1e-7
    bumped = x.copy()
    bumped[10, 2] += 1e-3  # q_10 off the double integrator by 1 mrad
    assert abs(qp.linear_violation(bumped) - 1e-3) < 1e-6
    fast = x.copy()
    fast[12, 6] = robot.qd_max[0] + 0.2  # velocity box exceeded by 0.2 rad/s (and dynamics)
    assert qp.linear_violation(fast) >= 0.2 - 1e-9
    tail = x.copy()
    tail[30, 0] += 0.05  # the pinned tail moved
    assert qp.linear_violation(tail) >= 0.05 - 1e-9


def test_sqp_returns_a_feasible_warm_start_without_a_qp(robot, planner_settings):
    """A warm start that satisfies every constraint is returned as it is, with no QP solve (the
    projection would have moved it to the minimum-acceleration motion)."""
    qp = TransportQP(QPStructure(32, ()))
    lim = _limits(robot)
    q0 = robot.home_q.copy()
    qp.set_problem(lim, q0, q0 + 0.3, horizon=28)
    qp.set_iterate(np.zeros((32, 18)), np.full((32, 18), 1e3), 1.0, [])
    x = qp.solve().x
    scale = default_trust_scale(robot.qd_max, robot.qdd_max)
    res = run_sqp(qp, [], x, scale, planner_settings.sqp)
    assert res.feasible
    assert res.qp_solves == 0
    np.testing.assert_array_equal(res.x, x)
    off = x.copy()
    off[5, 0] += 1e-3  # not dynamically consistent: projected by one QP
    res = run_sqp(qp, [], off, scale, planner_settings.sqp)
    assert res.feasible
    assert res.qp_solves == 1


def test_hopeless_rate_extrapolates_the_iteration_limit():
    slow = [0.01 * 0.96**k for k in range(8)]  # −4 % per iteration: ~110 more to reach 1e-4
    assert hopeless_rate(slow, 1e-4, iterations_left=17, window=5) == pytest.approx(0.96)
    assert hopeless_rate(slow, 1e-4, iterations_left=60, window=5) is None  # 2 × 60 > 110
    fast = [0.01 * 0.5**k for k in range(8)]  # halving: ~0 more needed
    assert hopeless_rate(fast, 1e-4, iterations_left=5, window=5) is None
    assert hopeless_rate(slow[:5], 1e-4, iterations_left=1, window=5) is None  # too short
    rising = [0.01 * 1.1**k for k in range(8)]
    assert hopeless_rate(rising, 1e-4, iterations_left=1, window=5) is None


@pytest.mark.parametrize("seed", range(20))
def test_search_with_warm_starts_from_failures_finds_the_answer(seed):
    """``warm_from_failures`` changes only the warm starts: the randomised oracle's answer is
    found, and each longer horizon of the growth phase starts from the last failure below."""
    rng = np.random.default_rng(500 + seed)
    linear = int(rng.integers(5, 60))
    threshold = linear + int(rng.integers(0, 40))
    h0 = int(rng.integers(1, 120))
    warm_from = []

    class Recording(_Oracle):
        def __call__(self, h, warm_x, warm_h):
            warm_from.append((h, warm_h))
            return super().__call__(h, warm_x, warm_h)

    oracle = Recording(threshold, linear)
    res = search_horizon(oracle, h0, h_max=400, warm_from_failures=True)
    assert res.horizon == threshold
    first_success = next((i for i, h in enumerate(oracle.calls) if h >= threshold), None)
    for i in range(1, first_success or 0):
        h, warm_h = warm_from[i]
        assert warm_h is not None
        assert warm_h < h


def test_retry_success_gallops_down_instead_of_bisecting_to_the_floor():
    """After the cold failure just above the answer succeeds warm, the search steps down by 1, 2,
    … from it rather than bisecting the whole range down to the floor."""
    calls = []

    def solve_at(h, warm_x, warm_h):
        calls.append(h)
        ok = h >= 40 or (h >= 35 and warm_x is not None)
        status = "feasible" if ok else "infeasible"
        return type("R", (), {"feasible": ok, "status": status, "x": np.zeros((1, 18))})()

    res = search_horizon(solve_at, 38, h_max=200, h_floor=10)
    assert res.horizon == 35
    below = [h for h in calls if h < 35]
    assert below
    assert min(below) >= 31


def _failed(violation):
    return type(
        "R",
        (),
        {"feasible": False, "status": "infeasible", "x": np.zeros((1, 18)), "violation": violation},
    )()


def test_failure_start_leaves_a_failure_chain_that_stopped_improving():
    """The growth phase slows the last failure down, unless it came no closer than the failure
    before it: then it restarts from the failure that came closest."""
    improving = {10: _failed(0.5), 11: _failed(0.2), 13: _failed(0.05)}
    assert failure_start(improving, [10, 11, 13]) == 13
    stuck = {10: _failed(0.5), 11: _failed(0.06), 13: _failed(0.09), 15: _failed(0.1)}
    assert failure_start(stuck, [10, 11, 13, 15]) == 11
    tie = {10: _failed(0.06), 11: _failed(0.06)}
    assert failure_start(tie, [10, 11]) == 11
    assert failure_start({10: _failed(0.3)}, [10]) == 10
    no_violation = {10: type("R", (), {"x": None})(), 11: type("R", (), {"x": None})()}
    assert failure_start(no_violation, [10, 11]) == 11  # results without a violation: the last


def test_search_restarts_a_stuck_failure_chain_from_the_closest_failure():
    """In the search itself: a chain whose violation rises again is continued from the failure
    that came closest, and the answer is still found."""
    violations = {20: 0.5, 22: 0.05, 25: 0.2, 28: 0.3}
    starts = []

    def solve_at(h, warm_x, warm_h):
        starts.append((h, warm_h))
        if h >= 30:
            return type(
                "R",
                (),
                {"feasible": True, "status": "feasible", "x": np.zeros((1, 18)), "violation": 0.0},
            )()
        return _failed(violations.get(h, 0.4))

    res = search_horizon(solve_at, 20, h_max=100, growth=1.1, warm_from_failures=True)
    assert res.horizon == 30
    growth = [s for s in starts if s[0] > 20][:4]
    assert growth[0] == (22, 20)
    assert growth[1] == (25, 22)  # 0.05 < 0.5: continue from the last failure
    assert growth[2] == (28, 22)  # 0.2 ≥ 0.05: restart from the closest failure
    assert growth[3] == (31, 22)
