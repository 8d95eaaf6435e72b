"""Presets on the paper's problems: the suction constraint holds at every waypoint (checked with
independent closed forms, not the constraint classes), and slowing inputs never speed a plan up.

GOMP-FIT uses an analytic model file written here with a *binding* limit (the datasheet model of
this gripper allows ~42 m/s², beyond what the arm reaches, so it would constrain nothing); GOMP-ST
uses the synthetic shear network of ``conftest`` (a known closed form).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from gompst.config import REPO_ROOT, settings
from gompst.constraints.multimodal_model import SuctionDatasheet, fit_multimodal
from gompst.planner import PlanRequest, plan
from gompst.problem import load_problem
from gompst.robot.model import GripperSpec, ObjectSettings
from gompst.robot.specific_force import specific_force

PROBLEMS = ("transport_0.8m", "transport_0.9m", "transport_1.0m")
A_FAIL = 14.0  # m/s², binding: J-GOMP reaches 16-22 m/s² on these problems
SHEAR = 5.0  # m/s², threshold of the GOMP-ST test network
TOL = 1e-3


def _problem(name):
    return load_problem(REPO_ROOT / "conf" / "problem" / "files" / f"{name}.yaml")


@pytest.fixture(scope="module")
def analytic_file(tmp_path_factory, params):
    sheet = SuctionDatasheet.from_settings(
        settings(params, "gripper", GripperSpec), settings(params, "object", ObjectSettings)
    )
    fit = fit_multimodal(sheet, 1.5)
    entry = fit.to_json()
    entry["a_fail_unimodal_m_s2"] = A_FAIL
    entry["poly_coeffs_increasing_rad"] = [0.4 * c for c in entry["poly_coeffs_increasing_rad"]]
    path = tmp_path_factory.mktemp("analytic") / "analytic.json"
    path.write_text(json.dumps({"source": {"test": True}, "masses": [entry]}))
    return path, np.asarray(entry["poly_coeffs_increasing_rad"]), entry["theta_max_rad"]


@pytest.fixture(scope="module")
def shear5_path(tmp_path_factory, shear_model_writer):
    path = tmp_path_factory.mktemp("shear5") / "h6" / "model.pt"
    shear_model_writer(path, h=6, t_step_s=0.024, threshold_m_s2=SHEAR)
    return path


def _plan(robot, planner_settings, cache, problem, planner, model=None, d_safe=None):
    req = PlanRequest(problem, planner, mass_kg=1.5, model_path=model, d_safe=d_safe)
    res = plan(req, robot, planner_settings, cache=cache)
    assert res.feasible, res.reason
    return res


def test_gompfit_unimodal_holds_at_every_waypoint(robot, planner_settings, qp_cache, analytic_file):
    problem = _problem("transport_0.8m")
    jg = _plan(robot, planner_settings, qp_cache, problem, "jgomp").trajectory
    res = _plan(robot, planner_settings, qp_cache, problem, "gompfit-unimodal", analytic_file[0])
    t = res.trajectory
    norm = np.linalg.norm(specific_force(robot, t.q, t.qd, t.qdd), axis=1)
    assert norm.max() <= A_FAIL + TOL
    # the limit binds: J-GOMP exceeds it, GOMP-FIT runs up against it
    assert np.linalg.norm(specific_force(robot, jg.q, jg.qd, jg.qdd), axis=1).max() > A_FAIL + 1
    assert norm.max() > A_FAIL - 1.0


def test_gompfit_multimodal_holds_at_every_waypoint(
    robot, planner_settings, qp_cache, analytic_file
):
    path, coeffs, theta_max = analytic_file
    res = _plan(
        robot, planner_settings, qp_cache, _problem("transport_0.9m"), "gompfit-multimodal", path
    )
    t = res.trajectory
    s = specific_force(robot, t.q, t.qd, t.qdd)
    theta = np.arctan2(np.hypot(s[:, 0], s[:, 1]), -s[:, 2])
    limit = np.polynomial.polynomial.polyval(np.minimum(theta, theta_max), coeffs)
    assert np.all(np.linalg.norm(s, axis=1) <= limit + TOL)


def test_gompst_holds_at_every_waypoint(
    robot, planner_settings, qp_cache, shear5_path, shear_probability
):
    res = _plan(
        robot, planner_settings, qp_cache, _problem("transport_1.0m"), "gompst", shear5_path, 0.3
    )
    t = res.trajectory
    s = specific_force(robot, t.q, t.qd, t.qdd)
    idx = np.maximum(np.arange(len(s))[:, None] - 5 + np.arange(6)[None, :], 0)
    g = shear_probability(s[idx], SHEAR)
    assert g.shape == (t.horizon + 1,)
    assert np.all(g <= 0.3 + TOL)


@pytest.mark.parametrize("name", PROBLEMS)
def test_lower_d_safe_is_never_faster(robot, planner_settings, qp_cache, shear5_path, name):
    problem = _problem(name)
    times = [
        _plan(robot, planner_settings, qp_cache, problem, "gompst", shear5_path, d).motion_time_s
        for d in (0.9, 0.5, 0.05)
    ]
    assert times == sorted(times), times
    if name == "transport_0.8m":  # the shortest transport lifts hardest: 0.05 binds there
        assert times[-1] > times[0], times


@pytest.mark.parametrize("name", PROBLEMS)
def test_lower_acceleration_bound_is_never_faster(robot, planner_settings, qp_cache, name):
    problem = _problem(name)
    slow = dataclasses.replace(robot, qdd_max=0.6 * robot.qdd_max)
    fast = _plan(robot, planner_settings, qp_cache, problem, "jgomp").motion_time_s
    slower = _plan(slow, planner_settings, qp_cache, problem, "jgomp").motion_time_s
    assert slower > fast


def test_scaled_start_is_feasible_and_not_slower(robot, planner_settings, qp_cache, shear5_path):
    """The (opt-in) time-scaled J-GOMP start of a constrained search gives a trajectory that
    passes the independent check, no slower than the Ruckig-started search, and torch's thread
    count is left as it was (the learned constraint runs single-threaded inside)."""
    import torch

    threads = torch.get_num_threads()
    problem = _problem("transport_0.8m")
    req = PlanRequest(problem, "gompst", mass_kg=1.5, model_path=shear5_path, d_safe=0.05)
    base = planner_settings
    new = plan(req, robot, dataclasses.replace(base, scaled_estimate=True), cache=qp_cache)
    old = plan(
        req,
        robot,
        dataclasses.replace(base, scaled_estimate=False, horizon_gallop=False),
        cache=qp_cache,
    )
    assert new.feasible, new.reason
    assert old.feasible, old.reason
    assert new.report.feasible
    assert new.horizon <= old.horizon
    assert torch.get_num_threads() == threads
