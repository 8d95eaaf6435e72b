"""The SQP's step rules on the learned constraint: backtracking along a rejected step and the
per-group linearisation margin (``gompst.planner.sqp``), on the paper's problems with the
synthetic shear network of ``conftest`` (a known closed form, checked independently)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gompst.config import REPO_ROOT
from gompst.planner import PlanRequest, plan
from gompst.planner.qp import QPCache
from gompst.problem import load_problem
from gompst.robot.specific_force import specific_force

PROBLEMS = ("transport_0.8m", "transport_0.9m", "transport_1.0m")
SHEAR = 5.0  # m/s², threshold of the test network
D_SAFE = 0.05  # binding on every paper problem


@pytest.fixture(scope="module")
def shear_path(tmp_path_factory, shear_model_writer):
    path = tmp_path_factory.mktemp("shear_steps") / "h6" / "model.pt"
    shear_model_writer(path, h=6, t_step_s=0.024, threshold_m_s2=SHEAR)
    return path


def _request(name, model, mass_kg=1.5):
    problem = load_problem(REPO_ROOT / "conf" / "problem" / "files" / f"{name}.yaml")
    return PlanRequest(problem, "gompst", mass_kg=mass_kg, model_path=model, d_safe=D_SAFE)


def _plans(robot, base, cache, model, **sqp_changes):
    settings = dataclasses.replace(base, sqp=dataclasses.replace(base.sqp, **sqp_changes))
    return [plan(_request(name, model), robot, settings, cache=cache) for name in PROBLEMS]


def _assert_same_plan(a, b):
    """Same motion time, QP solves and iterations, and bit-identical waypoints."""
    assert (a.motion_time_s, a.qp_solves, a.iterations) == (
        b.motion_time_s,
        b.qp_solves,
        b.iterations,
    )
    for name in ("q", "qd", "qdd"):
        assert np.array_equal(getattr(a.trajectory, name), getattr(b.trajectory, name))


def _worst_probability(robot, res, shear_probability):
    t = res.trajectory
    s = specific_force(robot, t.q, t.qd, t.qdd)
    idx = np.maximum(np.arange(len(s))[:, None] - 5 + np.arange(6)[None, :], 0)
    return float(shear_probability(s[idx], SHEAR).max())


@pytest.mark.not_per_mutant
def test_backtracking_saves_qp_solves_without_slowing_the_motion(
    robot, planner_settings, qp_cache, shear_path, shear_probability
):
    with_bt = _plans(robot, planner_settings, qp_cache, shear_path)
    without = _plans(robot, planner_settings, qp_cache, shear_path, backtrack_steps=())
    for a, b in zip(with_bt, without, strict=True):
        assert a.feasible, a.reason
        assert b.feasible, b.reason
        assert _worst_probability(robot, a, shear_probability) <= D_SAFE + 1e-3
        assert a.motion_time_s <= b.motion_time_s + 1e-9
    solves = [sum(r.qp_solves for r in rs) for rs in (with_bt, without)]
    assert solves[0] < solves[1], solves


@pytest.mark.not_per_mutant
def test_group_margin_is_per_constraint_and_keeps_the_bound(
    robot, planner_settings, qp_cache, shear_path, shear_probability
):
    """A margin named for the learned rows changes their steps only; any margin still gives
    trajectories within the true bound (the margin aims the QP, the check uses the bound)."""
    for margins in ({}, {"learned_suction": 0.1}, {"collision": 0.005}):
        for res in _plans(robot, planner_settings, qp_cache, shear_path, group_margins=margins):
            assert res.feasible, res.reason
            assert _worst_probability(robot, res, shear_probability) <= D_SAFE + 1e-3


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"group_margins": {"learned_suction": -0.1}}, "group_margins"),
        ({"backtrack_steps": (0.5, 1.0)}, "backtrack_steps"),
        ({"extrapolate_window": -1}, "extrapolate_window"),
    ],
)
def test_sqp_settings_reject_bad_step_rules(planner_settings, change, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(planner_settings.sqp, **change)


@pytest.mark.not_per_mutant
def test_lazy_trial_points_change_no_decision_and_save_evaluations(
    robot, planner_settings, shear_path, monkeypatch
):
    """Evaluating a trial point's groups cheapest first and stopping once the partial merit (a
    lower bound) fails the test gives bit-identical plans with fewer constraint evaluations.
    Each side gets its own QP cache, so the two share nothing but the inputs."""
    from gompst.constraints.collision import CollisionConstraint
    from gompst.constraints.learned import LearnedSuctionConstraint

    calls = {"n": 0}
    for cls in (CollisionConstraint, LearnedSuctionConstraint):
        original = cls.evaluate

        def counted(self, q, qd, qdd, _original=original):
            calls["n"] += 1
            return _original(self, q, qd, qdd)

        monkeypatch.setattr(cls, "evaluate", counted)
    lazy = _plans(robot, planner_settings, QPCache(), shear_path)
    n_lazy, calls["n"] = calls["n"], 0
    full = _plans(robot, planner_settings, QPCache(), shear_path, lazy_trials=False)
    n_full = calls["n"]
    for a, b in zip(lazy, full, strict=True):
        assert a.feasible, a.reason
        _assert_same_plan(a, b)
    assert n_lazy < n_full, (n_lazy, n_full)


@pytest.mark.not_per_mutant
def test_a_plans_answer_does_not_depend_on_what_the_cache_served_before(
    robot, planner_settings, shear_path
):
    """The same request planned first in a fresh cache and then after other problems (at other
    masses, same QP structures) gives the bit-identical trajectory: each plan starts its cached
    QPs from a fresh Clarabel solver, whose scaling comes from that plan's own data."""
    target = _request("transport_0.9m", shear_path)
    alone = plan(target, robot, planner_settings, cache=QPCache())
    cache = QPCache()
    for name, mass in (("transport_0.8m", 1.7), ("transport_0.9m", 1.3), ("transport_1.0m", 1.6)):
        plan(_request(name, shear_path, mass), robot, planner_settings, cache=cache)
    after = plan(target, robot, planner_settings, cache=cache)
    assert alone.feasible, alone.reason
    assert after.feasible, after.reason
    _assert_same_plan(after, alone)
