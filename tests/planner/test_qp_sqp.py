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
from gompst.planner.qp import (
    GroupStructure,
    LinearLimits,
    QPCache,
    QPSolution,
    QPStructure,
    TransportQP,
)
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


# ------------------------------------------------------------------------- the QP's assembly


def test_structure_keys_change_with_everything_compiled_into_the_problem():
    idx = np.arange(10)[:, None] + np.zeros((1, 2), dtype=int)
    g = GroupStructure("g", idx, (0, 1, 2))
    assert (g.rows, g.window) == (10, 2)
    variants = [
        GroupStructure("h", idx, (0, 1, 2)),
        GroupStructure("g", idx, (0, 1)),
        GroupStructure("g", np.roll(idx, 1, axis=0), (0, 1, 2)),
        GroupStructure("g", idx[:, :1], (0, 1, 2)),
    ]
    assert GroupStructure("g", idx.astype(np.int32), (0, 1, 2)).key == g.key
    assert len({g.key, *(v.key for v in variants)}) == 5
    s = QPStructure(12, (g,))
    assert s.solver == "CLARABEL"
    assert s.key == (12, "CLARABEL", (g.key,))
    others = [QPStructure(13, (g,)), QPStructure(12, (g,), "OSQP"), QPStructure(12, (g, g))]
    assert len({s.key, *(o.key for o in others)}) == 4


def test_limits_box_and_solution_properties():
    lim = LinearLimits(
        np.full(6, -1.0), np.full(6, 2.0), np.full(6, 3.0), np.full(6, 4.0), np.full(6, 5.0), 0.01
    )
    lo, hi = lim.box()
    np.testing.assert_array_equal(lo, [-1.0] * 6 + [-3.0] * 6 + [-4.0] * 6)
    np.testing.assert_array_equal(hi, [2.0] * 6 + [3.0] * 6 + [4.0] * 6)
    sol = QPSolution("optimal", np.zeros((3, 18)), [np.array([0.5, 1.0]), np.array([2.0])], 0.0, 0)
    assert sol.ok
    assert sol.slack_total == 3.5
    assert not QPSolution("infeasible", None, [], float("nan"), 0.0).ok


def _one_row_structure(n=24, k=12, col=0):
    """One constraint row on state column ``col`` of waypoint ``k`` (window 1)."""
    return QPStructure(n, (GroupStructure("row", np.array([[k]]), (col,)),))


def _one_row_linearisation(x_ref, bound, k=12, col=0, slope=1.0):
    """Row value ``slope·x[k, col]`` ≤ ``bound``, linearised at ``x_ref``."""
    excess = np.array([slope * x_ref[k, col] - bound])
    return (excess, np.array([[[slope]]]), None)


@pytest.mark.parametrize("direct", [True, False])
def test_a_linearised_row_bounds_the_solution_at_any_reference(robot, direct):
    """The row's right-hand side is ``J·x_ref − (value − upper)``: whatever the reference, the
    QP's solution keeps ``q_12[0] ≤ bound`` (active: the free motion goes further) with zero
    slack; the smoothness term is ½·w·Σ q̈²."""
    n, q0 = 32, robot.home_q.copy()
    q1 = q0 + np.array([0.4, 0.0, 0.0, 0.0, 0.0, 0.0])
    qp = TransportQP(_one_row_structure(n), direct=direct)
    qp.set_problem(_limits(robot), q0, q1, horizon=28, objective_weight=2.0)
    free = TransportQP(QPStructure(n, ()), direct=direct)
    free.set_problem(_limits(robot), q0, q1, horizon=28, objective_weight=2.0)
    free.set_iterate(np.zeros((n, 18)), np.full((n, 18), 1e3), 10.0, [])
    x_free = free.solve().x
    bound = x_free[12, 0] - 0.02  # below where the free motion is at waypoint 12
    rng = np.random.default_rng(2)
    for x_ref in (np.zeros((n, 18)), rng.normal(0.0, 0.3, (n, 18))):
        qp.set_iterate(x_ref, np.full((n, 18), 1e3), 1e4, [_one_row_linearisation(x_ref, bound)])
        sol = qp.solve()
        assert sol.ok, sol.status
        assert sol.x[12, 0] == pytest.approx(bound, abs=1e-6)
        assert sol.slack[0].shape == (1,)
        assert sol.slack_total < 1e-7
        assert sol.objective_smooth == pytest.approx(float(np.sum(sol.x[:, 12:] ** 2)), rel=1e-6)
        assert qp.linear_violation(sol.x) < 1e-7
    assert qp.stats.solves == 2
    assert qp.stats.solve_time_s > 0.0
    assert qp.stats.compile_time_s > 0.0


def test_direct_and_generic_paths_give_the_same_solution(robot):
    n, q0 = 32, robot.home_q.copy()
    q1 = q0 + np.array([0.4, -0.2, 0.1, 0.0, 0.3, 0.0])
    x_ref = np.tile(np.concatenate([q0, np.zeros(12)]), (n, 1))
    x_ref += np.random.default_rng(3).normal(0.0, 0.01, (n, 18))
    trust = np.full((n, 18), 1e3)
    trust[:, :6] = 0.5
    out = []
    for direct in (True, False):
        qp = TransportQP(_one_row_structure(n, k=8, col=1), direct=direct)
        qp.set_problem(_limits(robot), q0, q1, horizon=28)
        qp.set_iterate(x_ref, trust, 3.0, [_one_row_linearisation(x_ref, q0[1] - 0.3, 8, 1)])
        out.append(qp.solve())
    a, b = out
    assert a.ok, a.status
    assert b.ok, b.status
    np.testing.assert_allclose(a.x, b.x, atol=1e-6)
    np.testing.assert_allclose(a.slack[0], b.slack[0], atol=1e-6)
    assert a.slack_total > 0.01  # the row cannot be met from the start inside the trust box
    assert a.objective_smooth == pytest.approx(b.objective_smooth, rel=1e-5)


def test_the_trust_box_bounds_the_step_and_an_empty_box_falls_back_to_the_joint_box(robot):
    n, q0 = 32, robot.home_q.copy()
    q1 = q0 + np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    qp = TransportQP(QPStructure(n, ()))
    lim = _limits(robot)
    qp.set_problem(lim, q0, q1, horizon=22)
    x_ref = np.tile(np.concatenate([q0, np.zeros(12)]), (n, 1))
    x_ref[:22, 0] = q0[0] + 0.2 * (0.5 - 0.5 * np.cos(np.pi * np.arange(22) / 21))
    trust = np.full((n, 18), 1e3)
    trust[:, :6] = 0.02
    # waypoint 3's joint 2 is referenced 1 rad beyond its upper limit: box would be empty
    x_ref[3, 2] = robot.q_max[2] + 1.0
    qp.set_iterate(x_ref, trust, 1.0, [])
    sol = qp.solve()
    assert sol.ok, sol.status
    inside = np.ones((n, 18), dtype=bool)
    inside[3, 2] = False
    inside[22:] = False  # the pinned tail is not in the trust box
    assert np.all(np.abs(sol.x - x_ref)[:, :6][inside[:, :6]] <= 0.02 + 1e-7)
    assert sol.x[3, 2] <= robot.q_max[2] + 1e-7  # the joint box, not the empty trust box
    np.testing.assert_allclose(sol.x[22:, :6], np.tile(q1, (n - 22, 1)), atol=1e-7)
    with pytest.raises(ValueError, match=r"^trust box sizes must be >= 0$"):
        qp.set_iterate(x_ref, -trust, 1.0, [])


def test_an_infeasible_qp_reports_its_status_without_a_solution(robot):
    n, q0 = 16, robot.home_q.copy()
    qp = TransportQP(_one_row_structure(n, k=4))
    qp.set_problem(_limits(robot), q0, q0 + 1.5, horizon=3)  # 1.5 rad in 3 steps
    x_ref = np.zeros((n, 18))
    qp.set_iterate(x_ref, np.full((n, 18), 1e3), 1.0, [_one_row_linearisation(x_ref, 0.0, 4)])
    sol = qp.solve()
    assert "infeasible" in sol.status
    assert sol.x is None
    assert not sol.ok
    assert [s.shape for s in sol.slack] == [(1,)]
    assert sol.slack_total == 0.0
    assert np.isnan(sol.objective_smooth)


def test_qp_arguments_are_checked_with_their_names(robot):
    with pytest.raises(ValueError, match="the QP needs at least 2 waypoints, got 1"):
        TransportQP(QPStructure(1, ()))
    for bad in (np.array([[-1]]), np.array([[10]])):
        group = GroupStructure("suction", bad, (0,))
        with pytest.raises(
            ValueError, match=r"^constraint group 'suction': window index outside 0\.\.9$"
        ):
            TransportQP(QPStructure(10, (group,)))
    TransportQP(QPStructure(10, (GroupStructure("edge", np.array([[0], [9]]), (0,)),)))
    qp = TransportQP(_one_row_structure(10, k=5))
    lim, q0 = _limits(robot), robot.home_q
    for horizon in (0, 10):
        with pytest.raises(ValueError, match=f"horizon {horizon} outside 1..9 of this compiled QP"):
            qp.set_problem(lim, q0, q0, horizon=horizon)
    qp.set_problem(lim, q0, q0, horizon=9)
    qp.set_problem(lim, q0, q0, horizon=1)
    x, trust = np.zeros((10, 18)), np.ones((10, 18))
    row = _one_row_linearisation(x, 0.0, 5)
    for penalty in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=f"penalty must be finite and >= 0, got {penalty}"):
            qp.set_iterate(x, trust, penalty, [row])
    qp.set_iterate(x, trust, 0.0, [row])
    with pytest.raises(ValueError, match=r"^one linearisation per constraint group is required$"):
        qp.set_iterate(x, trust, 1.0, [])
    with pytest.raises(ValueError, match=r"parameter 'J0_0': shape \(1, 2\), not \(1, 1\)"):
        qp.set_iterate(x, trust, 1.0, [(np.zeros(1), np.zeros((1, 1, 2)), None)])
    with pytest.raises(ValueError, match="parameter 'b0': non-finite values"):
        qp.set_iterate(x, trust, 1.0, [(np.array([np.nan]), np.ones((1, 1, 1)), None)])


def test_qp_cache_evicts_the_oldest_and_counts_compiles():
    built = []

    def builder(structure):
        built.append(structure.n_waypoints)
        return TransportQP(structure)

    cache = QPCache(max_entries=2)
    a = cache.get(QPStructure(4, ()), builder)
    b = cache.get(QPStructure(5, ()), builder)
    assert cache.get(QPStructure(4, ()), builder) is a
    assert len(cache) == 2
    c = cache.get(QPStructure(6, ()), builder)  # evicts n=4, the oldest entry
    assert len(cache) == 2
    assert cache.get(QPStructure(5, ()), builder) is b
    assert cache.get(QPStructure(6, ()), builder) is c
    assert cache.get(QPStructure(4, ()), builder) is not a
    assert built == [4, 5, 6, 4]
    assert cache.compiles == 4
    assert len(QPCache()) == 0
    assert QPCache().max_entries == 64


def _two_rows_structure(n=32):
    """Two rows of one group on q[:, 0]: waypoint 10 (row 0) and waypoint 20 (row 1)."""
    return QPStructure(n, (GroupStructure("rows", np.array([[10], [20]]), (0,)),))


@pytest.mark.parametrize("direct", [True, False])
def test_each_row_of_a_group_is_its_own_constraint(robot, direct):
    """Two rows bound q_10[0] and q_20[0] separately; their sum would allow one of them to
    exceed its bound."""
    n, q0 = 32, robot.home_q.copy()
    q1 = q0 + np.array([0.4, 0.0, 0.0, 0.0, 0.0, 0.0])
    qp = TransportQP(_two_rows_structure(n), direct=direct)
    qp.set_problem(_limits(robot), q0, q1, horizon=28)
    x_ref = np.zeros((n, 18))
    bounds = np.array([q0[0] + 0.05, q0[0] + 0.5])  # row 0 binds, row 1 is slack
    excess = x_ref[[10, 20], 0] - bounds
    qp.set_iterate(x_ref, np.full((n, 18), 1e3), 1e4, [(excess, np.ones((2, 1, 1)), None)])
    sol = qp.solve()
    assert sol.status == "optimal"
    assert sol.x[10, 0] <= bounds[0] + 1e-6
    assert sol.x[20, 0] <= bounds[1] + 1e-6
    assert sol.x[10, 0] == pytest.approx(bounds[0], abs=1e-5)  # active
    assert sol.slack[0].shape == (2,)


def test_two_waypoints_are_enough_for_a_qp(robot):
    qp = TransportQP(QPStructure(2, ()))
    qp.set_problem(_limits(robot), robot.home_q, robot.home_q, horizon=1)
    qp.set_iterate(np.zeros((2, 18)), np.full((2, 18), 1e3), 1.0, [])
    sol = qp.solve()
    assert sol.ok, sol.status
    np.testing.assert_allclose(sol.x[:, :6], np.tile(robot.home_q, (2, 1)), atol=1e-8)


def test_linear_violation_sees_a_lower_bound_and_jerk(robot):
    qp = TransportQP(QPStructure(32, ()))
    q0 = robot.home_q.copy()
    q1 = q0 + np.array([0.5, -0.3, 0.2, 0.1, -0.4, 0.6])
    qp.set_problem(_limits(robot), q0, q1, horizon=28)
    qp.set_iterate(np.zeros((32, 18)), np.full((32, 18), 1e3), 1.0, [])
    x = qp.solve().x
    low = x.copy()
    low[5:7, 13] = -robot.qdd_max[1] - 0.3  # an acceleration 0.3 below its lower limit
    # (also off the dynamics; the box part alone is 0.3)
    assert qp.linear_violation(low) >= 0.3 - 1e-9
    assert qp._lo[5, 13] == -robot.qdd_max[1]
    # the solution itself, under a joint-2 lower limit raised 0.3 rad above its lowest
    # position: that box excess is the only violation
    q_min = robot.q_min.copy()
    q_min[2] = float(x[:, 2].min()) + 0.3
    raised = LinearLimits(q_min, robot.q_max, robot.qd_max, robot.qdd_max, robot.qddd_max, 0.024)
    qp.set_problem(raised, q0, q1, horizon=28)
    assert qp.linear_violation(x) == pytest.approx(0.3, abs=1e-7)


@pytest.mark.parametrize("direct", [True, False])
def test_solve_statistics_accumulate(robot, direct):
    n, q0 = 32, robot.home_q.copy()
    qp = TransportQP(QPStructure(n, ()), direct=direct)
    assert qp.stats.compile_time_s > 0.0  # building the CVXPY problem
    build = qp.stats.compile_time_s
    qp.set_problem(_limits(robot), q0, q0 + 0.2, horizon=28)
    qp.set_iterate(np.zeros((n, 18)), np.full((n, 18), 1e3), 1.0, [])
    import time

    t0 = time.perf_counter()
    first = qp.solve()
    second = qp.solve()
    wall = time.perf_counter() - t0
    assert first.status == second.status == "optimal"
    assert qp.stats.solves == 2
    assert 0.0 < first.solve_time_s <= wall
    assert qp.stats.solve_time_s == pytest.approx(first.solve_time_s + second.solve_time_s)
    assert 0.0 < qp.stats.solver_time_s <= qp.stats.solve_time_s
    assert qp.stats.compile_time_s > build  # + the solver set-up or CVXPY's compilation


def test_solver_options_reach_the_solver(robot):
    n, q0 = 32, robot.home_q.copy()
    qp = TransportQP(QPStructure(n, ()))
    qp.set_problem(_limits(robot), q0, q0 + np.array([0.5, -0.3, 0.2, 0.1, -0.4, 0.6]), horizon=28)
    qp.set_iterate(np.zeros((n, 18)), np.full((n, 18), 1e3), 1.0, [])
    qp.solver_options = {"max_iter": 1}
    starved = qp.solve()
    assert starved.status != "optimal"
    assert starved.x is None or starved.status == "optimal_inaccurate"
    qp.solver_options = {}
    assert qp.solve().status == "optimal"


def test_osqp_structures_solve_through_cvxpy_to_the_same_motion(robot):
    """The generic path with OSQP (its tight tolerances and polishing) agrees with Clarabel on
    an easy QP (OSQP, first order, runs out of iterations on tighter horizons: Clarabel is the
    planner's solver)."""
    n, q0 = 32, robot.home_q.copy()
    q1 = q0 + 0.1
    out = {}
    for solver in ("CLARABEL", "OSQP"):
        qp = TransportQP(QPStructure(n, (), solver))
        qp.set_problem(_limits(robot), q0, q1, horizon=30)
        qp.set_iterate(np.zeros((n, 18)), np.full((n, 18), 1e3), 1.0, [])
        out[solver] = qp.solve()
        assert out[solver].status == "optimal"
    np.testing.assert_allclose(out["OSQP"].x, out["CLARABEL"].x, atol=1e-5)


def test_an_inaccurate_generic_solve_is_reported_not_raised(robot):
    """CVXPY warns "Solution may be inaccurate" on OSQP's inaccurate answers: the generic path
    silences it and keeps the answer with its status (the final feasibility check judges it)."""
    import warnings

    n = 24
    qp = TransportQP(QPStructure(n, (), "OSQP"))
    qp.set_problem(_limits(robot), robot.home_q, robot.home_q + 0.1, horizon=n - 2)
    qp.set_iterate(np.zeros((n, 18)), np.full((n, 18), 1e3), 1.0, [])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sol = qp.solve()
    assert sol.status == "optimal_inaccurate"
    assert sol.ok


def _solved(robot, n=32, direct=True):
    qp = TransportQP(QPStructure(n, ()), direct=direct)
    q0 = robot.home_q.copy()
    qp.set_problem(_limits(robot), q0, q0 + np.array([0.3, -0.2, 0.1, 0.0, 0.2, 0.0]), horizon=28)
    qp.set_iterate(np.zeros((n, 18)), np.full((n, 18), 1e3), 1.0, [])
    return qp, qp.solve()


def test_a_zero_trust_box_pins_the_step_to_the_reference(robot):
    """Trust 0 is allowed and keeps the solution at a feasible reference (lower = upper is
    not an empty box); the default objective weight is 1: ½ Σ q̈²."""
    qp, first = _solved(robot)
    assert first.objective_smooth == pytest.approx(0.5 * float(np.sum(first.x[:, 12:] ** 2)))
    assert qp.horizon == 28
    qp.set_iterate(first.x, np.zeros((32, 18)), 1.0, [])
    pinned = qp.solve()
    assert pinned.ok, pinned.status
    np.testing.assert_allclose(pinned.x, first.x, atol=1e-7)


def test_a_tight_trust_box_binds(robot):
    qp, first = _solved(robot)
    ref = first.x.copy()
    bump = 0.006 * np.sin(np.pi * np.arange(28) / 28) ** 2  # 6 mm off the optimum, smoothly
    ref[:28, 0] += bump
    trust = np.full((32, 18), 1e3)
    trust[:, :6] = 0.002
    qp.set_iterate(ref, trust, 1.0, [])
    sol = qp.solve()
    assert sol.ok, sol.status
    step = np.abs(sol.x[:28, :6] - ref[:28, :6])
    assert step.max() <= 0.002 + 1e-7
    assert step.max() >= 0.002 - 1e-6  # the box is active


def test_a_row_over_a_window_sums_its_slots():
    """A window-2 row ``x[9, 0] + x[10, 0] ≤ b``: the rhs sums J·x_ref over both slots."""
    from gompst.config import load_params
    from gompst.robot.model import load_robot_from_params

    robot = load_robot_from_params(load_params())
    n, q0 = 32, robot.home_q.copy()
    q1 = q0 + np.array([0.4, 0.0, 0.0, 0.0, 0.0, 0.0])
    structure = QPStructure(n, (GroupStructure("pair", np.array([[9, 10]]), (0,)),))
    qp = TransportQP(structure)
    qp.set_problem(_limits(robot), q0, q1, horizon=28)
    x_ref = np.zeros((n, 18))
    x_ref[9, 0], x_ref[10, 0] = 0.3, 0.5  # the value at the reference: 0.8
    bound = 2 * q0[0] + 0.05
    excess = np.array([x_ref[9, 0] + x_ref[10, 0] - bound])
    qp.set_iterate(x_ref, np.full((n, 18), 1e3), 1e4, [(excess, np.ones((1, 2, 1)), None)])
    sol = qp.solve()
    assert sol.ok, sol.status
    assert sol.x[9, 0] + sol.x[10, 0] == pytest.approx(bound, abs=1e-6)
    assert sol.slack_total < 1e-7


def test_a_generic_infeasible_solve_reports_no_solution(robot):
    n, q0 = 16, robot.home_q.copy()
    qp = TransportQP(_one_row_structure(n, k=4), direct=False)
    qp.set_problem(_limits(robot), q0, q0 + 1.5, horizon=3)
    x_ref = np.zeros((n, 18))
    qp.set_iterate(x_ref, np.full((n, 18), 1e3), 1.0, [_one_row_linearisation(x_ref, 0.0, 4)])
    sol = qp.solve()
    assert "infeasible" in sol.status
    assert sol.x is None
    assert [s.tolist() for s in sol.slack] == [[0.0]]
    assert np.isnan(sol.objective_smooth)


@pytest.mark.parametrize("direct", [True, False])
def test_compilation_is_counted_once(robot, direct):
    qp, _ = _solved(robot, direct=direct)
    after_first = qp.stats.compile_time_s
    qp.solve()
    qp.solve()
    assert qp.stats.compile_time_s == after_first


@pytest.mark.parametrize("direct", [True, False])
def test_compile_time_adds_the_solver_setup_to_the_build(robot, direct):
    """``stats.compile_time_s``: building the problem (timed in the constructor) plus the
    solver's setup or CVXPY's compilation at the first solve; never more than the wall time of
    both."""
    import time

    n = 32
    t0 = time.perf_counter()
    qp = TransportQP(QPStructure(n, ()), direct=direct)
    built = qp.stats.compile_time_s
    assert 0.0 < built <= time.perf_counter() - t0
    q0 = robot.home_q.copy()
    qp.set_problem(_limits(robot), q0, q0 + 0.1, horizon=28)
    qp.set_iterate(np.zeros((n, 18)), np.full((n, 18), 1e3), 1.0, [])
    assert qp.solve().ok
    assert built < qp.stats.compile_time_s <= time.perf_counter() - t0
    setup = qp._direct.setup_time_s if direct else qp.problem.compilation_time
    assert setup > 0.0
    assert qp.stats.compile_time_s == pytest.approx(built + setup, rel=1e-12)
