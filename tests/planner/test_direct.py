"""The direct Clarabel path solves exactly the QP that ``Problem.solve`` would."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from gompst.planner.direct import DirectClarabel
from gompst.planner.qp import GroupStructure, LinearLimits, QPStructure, TransportQP

SETTINGS = {"iterative_refinement_enable": False, "tol_gap_abs": 1e-6, "tol_gap_rel": 1e-6}


def test_direct_and_cvxpy_paths_agree_on_seeded_qps(robot):
    """60 seeded QPs (random horizons, linearisations, trust boxes, penalties; some infeasible):
    the same status, and the same trajectory, slacks and objective to round-off. (Both solvers
    are updated in place along the same sequence; a fresh solver may pick another optimum of
    these degenerate QPs.)"""
    n = 24
    window = np.maximum(np.arange(n)[:, None] - 2 + np.arange(3)[None, :], 0)
    structure = QPStructure(
        n,
        (
            GroupStructure("window", window, tuple(range(18))),
            GroupStructure("q_only", np.arange(n)[:, None], tuple(range(6))),
        ),
    )
    direct, generic = TransportQP(structure), TransportQP(structure, direct=False)
    for qp in (direct, generic):
        qp.solver_options = SETTINGS
    limits = LinearLimits(
        robot.q_min, robot.q_max, robot.qd_max, robot.qdd_max, robot.qddd_max, 0.024
    )
    rng = np.random.default_rng(5)
    statuses = set()
    for _ in range(60):
        q0 = robot.home_q + rng.normal(scale=0.2, size=6)
        q1 = q0 + rng.normal(scale=0.1, size=6)
        horizon = int(rng.integers(12, n - 1))
        x_ref = np.zeros((n, 18))
        x_ref[:, :6] = np.linspace(q0, q1, n) + rng.normal(scale=0.02, size=(n, 6))
        lin = [
            (rng.normal(scale=0.1, size=n), rng.normal(size=(n, 3, 18)), None),
            (rng.normal(scale=0.01, size=n), rng.normal(size=(n, 1, 6)), None),
        ]
        trust = np.full((n, 18), rng.choice([0.05, 1.0, 50.0]))
        penalty = float(rng.choice([1e2, 1e5]))
        weight = rng.uniform(0.5, 2.0)
        solutions = []
        for qp in (direct, generic):
            qp.set_problem(limits, q0, q1, horizon=horizon, objective_weight=weight)
            qp.set_iterate(x_ref, trust, penalty, lin)
        for qp in (direct, generic):
            solutions.append(qp.solve())
        a, b = solutions
        assert a.status == b.status
        statuses.add(a.status)
        if a.ok:
            np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
            for sa, sb in zip(a.slack, b.slack, strict=True):
                np.testing.assert_allclose(sa, sb, rtol=0, atol=1e-9)
            assert a.objective_smooth == pytest.approx(b.objective_smooth, rel=1e-9, abs=1e-9)
    assert cp.OPTIMAL in statuses  # both kinds were exercised
    assert cp.INFEASIBLE in statuses
    assert direct.stats.solves == 60


def test_direct_path_rejects_what_it_cannot_read():
    x = cp.Variable(3, nonneg=True)
    p = cp.Parameter(3)
    with pytest.raises(ValueError, match="attribute"):
        DirectClarabel(cp.Problem(cp.Minimize(cp.sum_squares(x - p))))
    y = cp.Variable(3)
    with pytest.raises(ValueError, match="cones"):
        DirectClarabel(cp.Problem(cp.Minimize(cp.norm(y - p, 2))))
    with pytest.raises(ValueError, match="DPP"):
        DirectClarabel(cp.Problem(cp.Minimize(cp.sum_squares(y * p[0] * p[1]))))


def test_direct_settings_change_starts_a_new_solver():
    y = cp.Variable(2)
    p = cp.Parameter(2, value=np.array([1.0, -2.0]))
    solver = DirectClarabel(cp.Problem(cp.Minimize(cp.sum_squares(y - p)), [y >= 0]))
    first = solver.solve()
    np.testing.assert_allclose(first.values[y.id], [1.0, 0.0], atol=1e-7)
    solver.settings = {"max_iter": 1}
    assert solver.solve().status == cp.USER_LIMIT
    with pytest.raises(ValueError, match="unknown Clarabel setting"):
        solver.settings = {"not_a_setting": 1}
