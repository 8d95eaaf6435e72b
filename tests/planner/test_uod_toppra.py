"""The up-over-down + TOPP-RA baseline: TOPP-RA against Ruckig, the suction coefficients against
finite differences, the suction polytope against the multimodal model, and planned motions
against the multimodal bound and the obstacles (waypoints and the cell's 8 ms setpoints)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import ruckig
import toppra

from gompst.cell.executor import resample
from gompst.cli import EXIT_BAD_INPUT, EXIT_INFEASIBLE, main
from gompst.config import REPO_ROOT
from gompst.constraints.analytic import MultimodalConstraint, save_analytic_models
from gompst.constraints.multimodal_model import SuctionDatasheet, fit_multimodal
from gompst.constraints.suction_polytope import SuctionPolytope
from gompst.planner import PlanRequest, plan
from gompst.planner import uod_toppra as uod
from gompst.planner.session import collision_constraint
from gompst.problem import load_problem
from gompst.robot.specific_force import specific_force

PROBLEM = REPO_ROOT / "conf" / "problem" / "files" / "transport_0.9m.yaml"
# The vacuum the paper cell's pressure sensor reads at rest (results/paper/models/analytic.json):
# at this level the multimodal bound is active on the up-over-down path for heavy blocks.
MEASURED_VACUUM_KPA = 15.355
MASSES = (1.5, 2.2)


@pytest.fixture(scope="module")
def datasheet(robot):
    problem = load_problem(PROBLEM)
    sheet = SuctionDatasheet.from_gripper(robot.gripper, problem.footprint_m, 7850.0)
    return sheet.with_vacuum(MEASURED_VACUUM_KPA)


@pytest.fixture(scope="module")
def fits(datasheet):
    return {m: fit_multimodal(datasheet, m, a_grid_step=0.1) for m in MASSES}


@pytest.fixture(scope="module")
def analytic_file(tmp_path_factory, fits):
    path = tmp_path_factory.mktemp("uod") / "analytic.json"
    save_analytic_models(path, list(fits.values()), {"vacuum_kpa_gauge": MEASURED_VACUUM_KPA})
    return path


def _straight_path(start, goal) -> uod.UODPath:
    spline = toppra.SplineInterpolator([0.0, 1.0], np.stack([start, goal]))
    return uod.UODPath(spline, np.stack([start, goal]), 0.0, 0, math.inf)


def _ruckig_phase_synchronised(start, goal, qd_max, qdd_max, jerk) -> float:
    dofs = len(start)
    inp = ruckig.InputParameter(dofs)
    inp.current_position, inp.target_position = list(start), list(goal)
    inp.current_velocity = inp.current_acceleration = [0.0] * dofs
    inp.target_velocity = inp.target_acceleration = [0.0] * dofs
    inp.max_velocity, inp.max_acceleration = list(qd_max), list(qdd_max)
    inp.max_jerk = [jerk] * dofs
    inp.synchronization = ruckig.Synchronization.Phase
    traj = ruckig.Trajectory(dofs)
    assert ruckig.Ruckig(dofs).calculate(inp, traj) in (
        ruckig.Result.Working,
        ruckig.Result.Finished,
    )
    return float(traj.duration)


def test_toppra_matches_ruckig_on_a_straight_joint_path(robot, planner_settings):
    rng = np.random.default_rng(19)
    for _ in range(4):
        start = robot.home_q + rng.uniform(-0.3, 0.3, 6)
        goal = start + rng.uniform(-1.5, 1.5, 6)
        law, why = uod.parameterise(_straight_path(start, goal), robot, None, 400)
        assert law is not None, why
        t_ruckig = _ruckig_phase_synchronised(start, goal, robot.qd_max, robot.qdd_max, 1e7)
        assert abs(law.duration - t_ruckig) <= planner_settings.t_step_s
        assert abs(law.duration - t_ruckig) <= 0.01 * t_ruckig


def test_path_coefficients_match_finite_differences_of_the_tool_motion(robot):
    """s = a σ̈ + b σ̇² + c against the tool origin's position differentiated twice in time."""
    rng = np.random.default_rng(7)
    waypoints = robot.home_q + rng.uniform(-0.6, 0.6, (5, 6))
    spline = toppra.SplineInterpolator(np.linspace(0.0, 2.0, 5), waypoints)
    sigma0 = rng.uniform(0.2, 1.8, 6)
    speed, accel = rng.uniform(0.5, 2.0, 6), rng.uniform(-3.0, 3.0, 6)
    a, b, c = uod.path_coefficients(
        robot, np.asarray(spline(sigma0)), np.asarray(spline(sigma0, 1)), spline(sigma0, 2)
    )
    predicted = a * accel[:, None] + b * (speed**2)[:, None] + c
    h = 1e-4
    g = robot.model.gravity.linear
    for k in range(sigma0.size):
        times = np.array([-h, 0.0, h])
        sig = sigma0[k] + speed[k] * times + 0.5 * accel[k] * times**2
        poses = [robot.tool_pose(q) for q in np.asarray(spline(sig))]
        p = np.array([pose.translation for pose in poses])
        p_ddot = (p[0] - 2.0 * p[1] + p[2]) / h**2
        measured = poses[1].rotation.T @ (p_ddot - g)
        np.testing.assert_allclose(
            predicted[k], measured, atol=2e-4 * max(1.0, np.abs(measured).max())
        )
        # and the project's own specific force at the same state
        q, qd = spline(sigma0[k]), spline(sigma0[k], 1) * speed[k]
        qdd = spline(sigma0[k], 1) * accel[k] + spline(sigma0[k], 2) * speed[k] ** 2
        np.testing.assert_allclose(predicted[k], specific_force(robot, q, qd, qdd), atol=1e-9)


def test_polytope_contains_only_points_the_multimodal_model_holds(robot, fits, planner_settings):
    cfg = planner_settings.uod_toppra
    rng = np.random.default_rng(3)
    for mass, fit in fits.items():
        bound = MultimodalConstraint.from_fit(robot, fit)
        poly = SuctionPolytope.inscribed(
            fit.coeffs,
            fit.theta_max_rad,
            n_polar=cfg.polytope_polar,
            azimuths=cfg.polytope_azimuths,
        )
        reach = float(poly.vertices.max()) * 1.2
        s = rng.uniform(-reach, reach, (40_000, 3))
        inside = poly.contains(s)
        value, upper, _ = bound.row_values(s[inside])
        assert inside.sum() > 1_000, mass  # the test samples the polytope, not only outside it
        assert np.all(value <= upper + 1e-9), mass
        # the vertices lie on or inside the model's boundary; the stated error is small
        value, upper, _ = bound.row_values(poly.vertices)
        assert np.all(value <= upper + 1e-9)
        assert 0.0 < poly.radial_error < 0.08
        assert 0.9 < poly.volume_fraction < 1.0
        assert poly.n_faces > 100


@pytest.mark.parametrize("mass", MASSES)
def test_retimed_motion_keeps_the_bound_and_clears_the_obstacles(
    robot, planner_settings, analytic_file, fits, mass
):
    problem = load_problem(PROBLEM)
    request = PlanRequest(problem, "uod-toppra-multimodal", mass, analytic_file)
    result = plan(request, robot, planner_settings)
    assert result.feasible, result.reason
    traj = result.trajectory
    assert result.report.feasible  # the independent check: limits, jerk, collision, suction
    assert traj.metadata["peak_jerk_ratio"] <= 1.0 + 1e-6
    assert traj.metadata["raw_peak_jerk_ratio"] > 1.0  # TOPP-RA alone would exceed the jerk limit
    bound = MultimodalConstraint.from_fit(robot, fits[mass])
    setpoints = resample(traj, robot.control_period_s)
    for q, qd, qdd in ((traj.q, traj.qd, traj.qdd), (setpoints.q, setpoints.qd, setpoints.qdd)):
        cv = bound.values(q, qd, qdd)
        assert cv.worst_violation <= 1e-3
    collision = collision_constraint(
        problem, robot, mass, planner_settings, planner_settings.t_step_s
    )
    margin = planner_settings.collision_margin_m
    assert collision.all_distances(setpoints.q).min() >= margin - 1e-3
    assert collision.all_distances(traj.q).min() >= margin


def test_the_suction_bound_slows_heavy_blocks(robot, planner_settings, analytic_file):
    problem = load_problem(PROBLEM)
    times = {}
    for preset in ("uod-toppra", "uod-toppra-multimodal"):
        model = analytic_file if preset.endswith("multimodal") else None
        res = plan(PlanRequest(problem, preset, 2.2, model), robot, planner_settings)
        assert res.feasible, res.reason
        times[preset] = res.trajectory.metadata["toppra_time_s"]
    assert times["uod-toppra-multimodal"] > times["uod-toppra"] * 1.1


def test_path_is_collision_free_with_the_coal_model(robot, planner_settings):
    problem = load_problem(PROBLEM)
    resolved = PlanRequest(problem, "uod-toppra", 2.2).resolve(robot, planner_settings)
    collision = collision_constraint(
        problem, robot, 2.2, planner_settings, planner_settings.t_step_s
    )
    path = uod.up_over_down_path(
        robot,
        resolved.start_q,
        resolved.goal_q,
        obstacle_top_z=max(b.top_z for b in problem.obstacles),
        block_height_m=problem.block(2.2).size_m[2],
        collision=collision,
        margin_m=planner_settings.collision_margin_m,
        cfg=planner_settings.uod_toppra,
    )
    dense = np.asarray(path.spline(np.linspace(0.0, path.length, 2000)))
    assert collision.all_distances(dense).min() >= planner_settings.collision_margin_m - 1e-3
    # the lift starts straight up: the tool's first waypoint above the start is vertical of it
    top = robot.tool_pose(path.waypoints[1]).translation
    bottom = robot.tool_pose(path.waypoints[0]).translation
    np.testing.assert_allclose(top[:2], bottom[:2], atol=1e-5)
    assert top[2] == pytest.approx(path.clearance_z_m, abs=1e-5)


def _cli(capsys, *argv):
    code = main(["plan", *map(str, argv)])
    return code, json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_cli_reports_toppra_failure_as_infeasible(tmp_path, capsys, monkeypatch, analytic_file):
    real = SuctionPolytope.inscribed

    def too_small(*args, **kwargs):  # a polytope that excludes even the block at rest
        poly = real(*args, **kwargs)
        return SuctionPolytope(
            poly.normals,
            poly.offsets * 0.3,
            poly.vertices * 0.3,
            poly.radial_error,
            poly.volume_fraction,
            poly.coeffs,
            poly.theta_max_rad,
        )

    monkeypatch.setattr(SuctionPolytope, "inscribed", staticmethod(too_small))
    out = tmp_path / "t.npz"
    argv = ("--problem", PROBLEM, "--planner", "uod-toppra-multimodal", "--mass", 1.5)
    code, payload = _cli(capsys, *argv, "--model", analytic_file, "--out", out)
    assert code == EXIT_INFEASIBLE
    assert "TOPP-RA found no parameterisation" in payload["reason"]
    assert not out.exists()
    code, payload = _cli(
        capsys,
        "--problem",
        PROBLEM,
        "--planner",
        "uod-toppra",
        "--model",
        analytic_file,
        "--out",
        out,
    )
    assert code == EXIT_BAD_INPUT  # uod-toppra has no suction model
    assert "--model does not apply to uod-toppra" in json.dumps(payload)


def test_time_law_is_consistent(robot):
    """σ, σ̇ and ∫σ of the TOPP-RA law are each other's derivatives; the box filter keeps the
    end points and adds its width to the duration."""
    start = robot.home_q
    law, _ = uod.parameterise(_straight_path(start, start + 0.8), robot, None, 100)
    t = np.linspace(-0.1, law.duration + 0.3, 4001)
    sig, sd, _, area = law.evaluate(t)
    np.testing.assert_allclose(np.gradient(area, t), sig, atol=2e-3)
    np.testing.assert_allclose(np.gradient(sig, t), sd, atol=2e-2)
    tau = 0.2
    sm = law.smoothed(np.array([0.0, law.duration + tau]), tau)
    np.testing.assert_allclose(sm[0], [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(sm[1:3], 0.0, atol=1e-12)
